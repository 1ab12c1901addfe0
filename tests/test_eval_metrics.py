"""The paper's metrics on hand-constructed episodes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from eval.matrix import to_markdown
from eval.metrics import EpisodeRecorder, aggregate, episode_metrics, mean_ci95
from eval.paper import PAPER_TABLES, paper_row


@pytest.mark.fast
def test_episode_metrics_by_hand():
    m = episode_metrics([0.01, 0.03, 0.02], [0.1, 0.3, 0.2], [1.0, -0.5, 0.25], lost=True, max_cycles=1000)
    assert m["steps"] == 3
    assert m["distance_error_m"] == pytest.approx(0.02)
    assert m["angle_error_rad"] == pytest.approx(0.2)
    assert m["return"] == pytest.approx(0.75)
    assert m["lost"] and not m["success"]
    full = episode_metrics([0.0] * 1000, [0.0] * 1000, [0.0] * 1000, lost=False, max_cycles=1000)
    assert full["success"] and full["steps"] == 1000


@pytest.mark.fast
def test_recorder_matches_the_function():
    recorder = EpisodeRecorder()
    for d, a, r in [(0.05, 0.2, -0.25), (0.01, 0.1, 0.14)]:
        recorder.record({"distance_error": d, "angle_error": a}, r, terminated=False)
    recorder.record({"distance_error": 0.03, "angle_error": 0.6}, -0.52, terminated=True)
    m = recorder.metrics(max_cycles=1000)
    assert m == episode_metrics([0.05, 0.01, 0.03], [0.2, 0.1, 0.6], [-0.25, 0.14, -0.52], True, 1000)


@pytest.mark.fast
def test_aggregate_with_confidence_intervals():
    episodes = [
        episode_metrics([0.01] * 1000, [0.1] * 1000, [0.0] * 1000, False, 1000),
        episode_metrics([0.03] * 500, [0.3] * 500, [0.0] * 500, True, 1000),
    ]
    table = aggregate(episodes)
    assert table["episodes"] == 2
    assert table["steps_per_episode"] == pytest.approx(750)
    assert table["distance_error_m"] == pytest.approx(0.02)  # mean of the episodes' means
    assert table["lost_rate"] == pytest.approx(0.5) and table["success_rate"] == pytest.approx(0.5)
    # two values 1000 and 500: sample std 353.55, 1.96 * 353.55 / sqrt(2) = 490
    assert table["steps_per_episode_ci95"] == pytest.approx(490.0, rel=1e-3)
    mean, ci = mean_ci95([4.0])
    assert mean == 4.0 and ci is None
    with pytest.raises(ValueError):
        mean_ci95([])
    with pytest.raises(ValueError, match="at least one step"):
        episode_metrics([], [], [], False, 1000)


@pytest.mark.fast
def test_paper_figures_match_the_shared_tables():
    """eval.paper carries the paper's figures; tests/data/paper_tables.json is a copy of
    the paper's tables as data (shared/paper/tables.json)."""
    tables = json.loads((Path(__file__).parent / "data" / "paper_tables.json").read_text())["tables"]
    for table_id, (setup, action, rows) in PAPER_TABLES.items():
        assert tables[table_id]["setup"] == setup and tables[table_id]["agent"] == action
        for reward, (distance, steps) in rows.items():
            assert tables[table_id]["rows"][reward] == [distance, steps]
    assert paper_row("setup1", "discrete", "td") == (0.009, 969)
    assert paper_row("obstacles", "discrete", "td") is None  # the paper has no such table


@pytest.mark.fast
def test_matrix_lost_rates_get_wilson_intervals_inside_0_1():
    def cell(column: str, lost_rate: float, lost_ci: float) -> dict:
        return {"tracker": "t", "action_type": "discrete", "column": column, "target": "setup", "setup": column,
                "episodes": 100, "steps_per_episode": 900.0, "steps_per_episode_ci95": 20.0,
                "distance_error_m": 0.05, "distance_error_m_ci95": 0.01, "lost_rate": lost_rate,
                "lost_rate_ci95": lost_ci}

    text = to_markdown([cell("setup1", 0.0, 0.0), cell("setup2", 1.0, 0.0), cell("obstacles", 0.02, 0.027)], 100)
    row = next(line for line in text.splitlines() if line.startswith("| t |"))
    assert row == ("| t | 900 ± 20 / 0.050 ± 0.010 / 0.00 [0.00, 0.04] | 900 ± 20 / 0.050 ± 0.010 / 1.00 [0.96, 1.00] "
                   "| 900 ± 20 / 0.050 ± 0.010 / 0.02 [0.01, 0.07] |")
    assert "Wilson" in text.splitlines()[0]

"""The evaluation runner and the tables mode, on tiny checkpoints and short episodes."""

from __future__ import annotations

import csv
import json
import shutil

import pytest

from eval.runner import evaluate
from eval.tables import COLUMNS, TABLES, build_tables, write_tables
from train.config import TrainConfig
from train.run import train

SHORT = {"max_cycles": 8}


@pytest.fixture(scope="module")
def tiny_trackers(tmp_path_factory):
    """trackers/setup1_<action>_<reward> for all six, from two tiny training runs."""
    root = tmp_path_factory.mktemp("trackers")
    for action_type in ("discrete", "continuous"):
        run = root / f"run_{action_type}"
        train(TrainConfig(n_steps=64, batch_size=32, n_epochs=1, timesteps=64, action_type=action_type), run,
              progress=False)
        for reward in ("negative", "hint", "td"):
            dst = root / f"setup1_{action_type}_{reward}"
            dst.mkdir()
            for name in ("model.zip", "config.json"):
                shutil.copyfile(run / name, dst / name)
    return root


def test_tables_have_all_tables_rows_and_columns(tiny_trackers, tmp_path):
    rows = build_tables(tiny_trackers, episodes=1, env_overrides=SHORT)
    assert [r["table"] for r in rows[::6]] == ["II", "III", "IV", "V", "VI", "VI-discrete"]
    for table in TABLES:
        assert [r["row"] for r in rows if r["table"] == table] == [
            "negative", "hint", "td", "random", "privileged", "passive"]
    ii_td = next(r for r in rows if r["table"] == "II" and r["row"] == "td")
    assert (ii_td["paper_distance_error_m"], ii_td["paper_steps_per_episode"]) == (0.009, 969)
    assert all(r["paper_steps_per_episode"] is None for r in rows if r["table"] == "VI-discrete")
    assert all(1 <= r["steps_per_episode"] <= 8 for r in rows)
    write_tables(rows, tmp_path, episodes=1)
    with open(tmp_path / "tables.csv") as handle:
        table = list(csv.DictReader(handle))
    assert list(table[0]) == COLUMNS and len(table) == 36
    assert json.loads((tmp_path / "tables.json").read_text())["rows"][0]["table"] == "II"
    markdown = (tmp_path / "tables.md").read_text()
    assert markdown.count("### Table") == 6 and "Proposed (TD)" in markdown


def test_results_do_not_depend_on_the_number_of_processes():
    one = evaluate("passive", "setup2", episodes=4, processes=1, env_overrides={"max_cycles": 30})
    two = evaluate("passive", "setup2", episodes=4, processes=2, env_overrides={"max_cycles": 30})
    assert one == two
    assert [e["seed"] for e in one["per_episode"]] == [1_000_000, 1_000_001, 1_000_002, 1_000_003]


def test_unknown_tracker_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="neither a baseline"):
        evaluate(str(tmp_path / "nothing"), "setup1", episodes=1)

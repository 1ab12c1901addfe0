"""The committed tables replay: a shipped tracker plays the tables' episodes bit for bit
(same seeds, same metrics), so later changes of the code have not changed an episode."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from eval.runner import evaluate

ROOT = Path(__file__).resolve().parents[1]
TABLES = ROOT / "results" / "tables" / "tables.json"  # one tracker per row: trackers/setup1_*
SEED_TABLES = ROOT / "results" / "tables_seeds" / "tables.json"  # several seeds per row: trackers/seeds/*


def _replay_rows(tables: Path) -> list[tuple[str, str, dict]]:
    """(tracker, setup, first recorded episode) for one row of each learned tracker: a table
    on setup 2 or the obstacle setup where there is one (not the training setup). In a table
    over training seeds, the last seed's tracker of each row."""
    rows = json.loads(tables.read_text())["rows"]
    chosen: dict[str, tuple[str, str, dict]] = {}
    for row in rows:
        if row["row"] not in ("negative", "hint", "td"):
            continue
        if row.get("per_seed"):
            seed = row["per_seed"][-1]
            tracker, episodes = seed["tracker"], seed["per_episode"]
        else:
            tracker, episodes = f"trackers/setup1_{row['action_type']}_{row['row']}", row["per_episode"]
        if row["setup"] != "setup1" or tracker not in chosen:
            chosen.setdefault(tracker, (tracker, row["setup"], episodes[0]))
            if row["setup"] != "setup1":
                chosen[tracker] = (tracker, row["setup"], episodes[0])
    return sorted(chosen.values())


@pytest.mark.parametrize("tracker, setup, episode", _replay_rows(TABLES) + _replay_rows(SEED_TABLES),
                         ids=lambda v: str(v)[:48])
def test_shipped_tracker_replays_the_tables_episode(tracker, setup, episode):
    result = evaluate(str(ROOT / tracker), setup, episodes=1, seed_start=episode["seed"])
    assert result["per_episode"][0] == episode

"""The shipped trackers replay their recorded episodes bit for bit on any x86-64 CPU, and
the committed tables are those episodes.

``tests/data/replay_episodes.json`` holds, for one row of each shipped tracker (a table
on setup 2 or the obstacle setup where there is one), its first episode as this version
plays it: the learned policies act in float64 (:mod:`pz_activetrack.policies.portable_inference`),
so the episode is the same whatever kernels torch picks. A change of a reward term, a
drive constant or the lost rule changes these episodes and fails the test. Rewrite them,
after a change that is meant to change episodes, with::

    .venv/bin/python tests/test_replay.py --record

The tables' own episodes: a discrete tracker's are the same bits. A continuous tracker's
were recorded with float32 actions on one CPU; they are within :data:`TABLE_TOLERANCE`
of the portable episode (the measured spread, docs/evaluation.md) with the same number
of steps. Their returns are not compared: the hint reward's thresholds and the TD
reward's telescoping sum turn tiny differences of the errors into large ones of the return.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from eval.runner import evaluate
from pz_activetrack.policies.portable_inference import inference_environment
from pz_activetrack.tools.atomic import write_json_atomic

ROOT = Path(__file__).resolve().parents[1]
TABLES = ROOT / "results" / "tables" / "tables.json"  # one tracker per row: trackers/setup1_*
SEED_TABLES = ROOT / "results" / "tables_seeds" / "tables.json"  # several seeds per row: trackers/seeds/*
GOLDEN = ROOT / "tests" / "data" / "replay_episodes.json"
# A continuous tracker's float32 table episode against its portable replay: the largest
# differences over the six replayed episodes were 6e-5 m and 3e-4 rad (2026-12-21).
TABLE_TOLERANCE = {"distance_error_m": 2e-4, "angle_error_rad": 1e-3}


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


ROWS = _replay_rows(TABLES) + _replay_rows(SEED_TABLES)


def _key(tracker: str, setup: str) -> str:
    return f"{tracker}@{setup}"


def _golden() -> dict:
    return json.loads(GOLDEN.read_text())["episodes"]


def _replay(tracker: str, setup: str, seed: int) -> dict:
    return evaluate(str(ROOT / tracker), setup, episodes=1, seed_start=seed)["per_episode"][0]


@pytest.mark.parametrize("tracker, setup, episode", ROWS, ids=lambda v: str(v)[:48])
def test_shipped_tracker_replays_its_recorded_episode(tracker, setup, episode):
    golden = _golden()[_key(tracker, setup)]
    assert golden["seed"] == episode["seed"]
    assert _replay(tracker, setup, episode["seed"]) == golden


@pytest.mark.fast
@pytest.mark.parametrize("tracker, setup, episode", ROWS, ids=lambda v: str(v)[:48])
def test_the_tables_hold_the_replayed_episodes(tracker, setup, episode):
    golden = _golden()[_key(tracker, setup)]
    if "_discrete_" in tracker:
        assert episode == golden
        return
    assert episode["steps"] == golden["steps"] and episode["lost"] == golden["lost"]
    for metric, tolerance in TABLE_TOLERANCE.items():
        assert abs(episode[metric] - golden[metric]) <= tolerance, metric


def record() -> None:
    episodes = {_key(tracker, setup): _replay(tracker, setup, episode["seed"]) for tracker, setup, episode in ROWS}
    write_json_atomic(GOLDEN, {"command": "python tests/test_replay.py --record", "inference": inference_environment(),
                               "episodes": episodes})


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        sys.exit("usage: python tests/test_replay.py --record   (rewrites tests/data/replay_episodes.json)")
    record()

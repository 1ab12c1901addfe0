"""Teams of trackers against scripted targets: ``python -m eval teams``.

Every tracker of a team setup (:data:`pz_activetrack.envs.setups.TEAMS`) is driven by its own
instance of the same tracker spec (a baseline, or a learned tracker whose one policy all
trackers share), the targets by the setup's scripted policy. Per episode each tracker
is scored as in the paper (its steps in the episode, its mean distance error |d - s|,
whether it lost its target) and the episode's metrics are the mean over the team's
trackers; aggregates over episodes are means with 95 % CIs, as everywhere in
:mod:`eval`. Written to ``OUT/teams.md`` and ``OUT/teams.json`` after every cell
(atomically); cells already there (same tracker model, setup, episodes, seeds) are kept.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pz_activetrack.envs import setups
from pz_activetrack.envs.setups import make_tracker_parallel_env
from pz_activetrack.tools.atomic import write_json_atomic, write_text_atomic
from pz_activetrack.tools.cli import progress_bar
from pz_activetrack.tools.runs import git_commit

from .matrix import mean_with_ci95, model_digest
from .metrics import EpisodeRecorder, aggregate
from .runner import BASELINES, EVAL_SEED_START, make_tracker, tracker_env_kwargs

TEAM_METRICS = ("steps", "distance_error_m", "angle_error_rad", "lost", "success", "return")


def team_episode(env, policies: dict, seed: int, max_cycles: int) -> dict:
    """One episode of a tracker-only team env; the mean over trackers of each one's metrics."""
    observations, infos = env.reset(seed=seed)
    recorders = {tracker: EpisodeRecorder() for tracker in policies}
    for tracker, policy in policies.items():
        policy.reset(None if seed is None else seed + int(tracker.split("_")[1]))
    while env.agents:
        actions = {}
        for tracker in env.agents:
            policy = policies[tracker]
            obs = observations[tracker]
            actions[tracker] = policy.act(obs, infos[tracker]) if policy.uses_info else policy.act(obs)
        observations, rewards, terminations, _, infos = env.step(actions)
        for tracker in rewards:
            recorders[tracker].record(infos[tracker], rewards[tracker], terminations[tracker])
    each = [recorder.metrics(max_cycles) for recorder in recorders.values()]
    return {"seed": seed, **{k: float(np.mean([float(m[k]) for m in each])) for k in TEAM_METRICS},
            "per_tracker": each}


def evaluate_team(tracker: str, setup: str, episodes: int, seed_start: int = EVAL_SEED_START,
                  action_type: str = "discrete", env_overrides: dict | None = None) -> dict:
    kwargs, frame_stack = tracker_env_kwargs(tracker, action_type)
    kwargs.update(env_overrides or {})
    env = make_tracker_parallel_env(setup, kwargs, frame_stack)
    try:
        policies = {t: make_tracker(tracker, env) for t in env.possible_agents}
        max_cycles = env.unwrapped.config.max_cycles
        per_episode = [team_episode(env, policies, seed_start + i, max_cycles) for i in range(episodes)]
    finally:
        env.close()
    return {"tracker": tracker, "setup": setup, "action_type": kwargs["action_type"], "seed_start": seed_start,
            **aggregate(per_episode), "per_episode": per_episode}


def build_team_table(trackers: list[str], team_setups: list[str], episodes: int, seed_start: int = EVAL_SEED_START,
                     baseline_action_type: str = "continuous", env_overrides: dict | None = None,
                     out: Path | None = None, progress: bool = True) -> list[dict]:
    own = out / "teams.json" if out is not None else None
    done = {}
    if own is not None and own.is_file():
        done = {(c["tracker"], c["setup"], c["episodes"], c["seed_start"], c.get("model_digest")): c
                for c in json.loads(own.read_text())["cells"]}
    cells = []
    for tracker, setup in progress_bar([(t, s) for t in trackers for s in team_setups], desc="teams", unit="cell",
                                       enabled=progress):
        digest = model_digest(tracker)
        name = tracker if tracker in BASELINES else Path(tracker).name
        key = (name, setup, episodes, seed_start, digest)
        if key in done and not env_overrides:
            cells.append(done[key])
            continue
        result = evaluate_team(tracker, setup, episodes, seed_start, baseline_action_type, env_overrides)
        cells.append({**{k: v for k, v in result.items() if k != "tracker"}, "tracker": name,
                      "tracker_spec": tracker, "model_digest": digest})
        if out is not None:
            write_team_table(cells, out, episodes)
    return cells


def to_markdown(cells: list[dict], episodes: int) -> str:
    columns = list(dict.fromkeys(c["setup"] for c in cells))
    rows = list(dict.fromkeys(c["tracker"] for c in cells))
    lines = [f"Per team: each tracker's steps (max 1000) / mean distance error (m) / lost rate, averaged over the "
             f"team's trackers; {episodes} fixed-seed episodes per cell, mean ± 95 % CI.", "",
             "| tracker | " + " | ".join(f"{c} ({_size(c)})" for c in columns) + " |", "|---|" + "---|" * len(columns)]
    for row in rows:
        line = [row]
        for column in columns:
            cell = next((c for c in cells if (c["tracker"], c["setup"]) == (row, column)), None)
            line.append("-" if cell is None else " / ".join(
                mean_with_ci95(cell, name, digits)
                for name, digits in (("steps_per_episode", 0), ("distance_error_m", 3), ("lost_rate", 2))))
        lines.append("| " + " | ".join(line) + " |")
    return "\n".join(lines) + "\n"


def _size(setup: str) -> str:
    n, m, assignment = setups.TEAMS[setup]
    return f"{n}v{m}, {assignment}"


def write_team_table(cells: list[dict], out: Path, episodes: int) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "teams.json", {"episodes": episodes, "commit": git_commit(), "cells": cells})
    write_text_atomic(out / "teams.md", to_markdown(cells, episodes))

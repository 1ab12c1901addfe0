"""Evaluation matrix: every tracker against every target, with the tables' metrics.

Rows are trackers (:mod:`eval.runner` specs: shipped or run folders, baselines), columns
are targets: a setup name (``setup1``, ``setup2``, ``obstacles``: the setup's world and
scripted target) or any other :mod:`eval.targets` spec (e.g. a learned adversary's
``model.zip``), played in the world of ``target_setup`` (setup 1's empty arena by
default). Each cell is ``episodes`` fixed-seed episodes, as in the tables. Cells already
computed with the same tracker, action type, setup, target, episodes and seeds can be
taken from earlier results (``reuse``: ``tables.json`` or ``matrix.json`` files), so the
matrix does not redo the tables' 100-episode runs.

Written to ``OUT/matrix.md``, ``OUT/matrix.csv`` and ``OUT/matrix.json`` after every cell,
atomically.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
from pathlib import Path

from pz_activetrack.envs.setups import SETUPS
from pz_activetrack.policies.targets import target_label
from pz_activetrack.tools.atomic import write_json_atomic, write_text_atomic
from pz_activetrack.tools.cli import progress_bar
from pz_activetrack.tools.runs import git_commit

from .metrics import wilson_ci95
from .runner import BASELINES, EVAL_SEED_START, evaluate, learned_tracker_model, tracker_env_kwargs

COLUMNS = ["tracker", "action_type", "target", "setup", "episodes", "steps_per_episode", "steps_per_episode_ci95",
           "distance_error_m", "distance_error_m_ci95", "angle_error_rad", "lost_rate", "lost_rate_ci95",
           "success_rate", "model_digest"]


def _column(target: str, target_setup: str) -> tuple[str, str | None]:
    """(setup, target spec or None for the setup's own) of a column."""
    return (target, None) if target in SETUPS else (target_setup, target)


def _key(tracker: str, action_type: str, setup: str, target: str | None, episodes: int, seed_start: int,
         digest: str | None = None):
    name = tracker if tracker in BASELINES else Path(tracker).name
    return (name, action_type, setup, target_label(target), episodes, seed_start, digest)


def model_digest(tracker: str) -> str | None:
    """SHA-256 prefix of a learned tracker's model.zip: a retrained tracker of the same
    name never reuses the old one's cells. None for the baselines."""
    if tracker in BASELINES:
        return None
    return hashlib.sha256(learned_tracker_model(tracker).read_bytes()).hexdigest()[:16]


def _cached(reuse: list[Path]) -> dict:
    cells = {}
    for path in reuse:
        data = json.loads(Path(path).read_text())
        for r in data.get("rows", data.get("cells", [])):
            if r.get("tracker") is None:
                continue
            key = _key(r["tracker"], r["action_type"], r["setup"], None if r.get("target", "setup") == "setup"
                       else r["target"], int(r["episodes"]), int(r.get("seed_start", data.get("seed_start", -1))),
                       r.get("model_digest"))
            cells[key] = r
    return cells


def build_matrix(trackers: list[str], targets: list[str], episodes: int = 100, processes: int = 1,
                 seed_start: int = EVAL_SEED_START, target_setup: str = "setup1",
                 baseline_action_type: str = "discrete", env_overrides: dict | None = None,
                 reuse: list[Path] | None = None, out: Path | None = None, progress: bool = True,
                 tracker_episodes: dict[str, int] | None = None, compute: bool = True) -> list[dict]:
    """Every tracker against every column, ``episodes`` per cell (``tracker_episodes``: other
    counts for some trackers, e.g. slow baselines; the table marks those cells). With
    ``compute=False`` only the cells found in ``reuse`` (the table of a run still going on
    or stopped, its missing cells shown as "-")."""
    cache = _cached(reuse or []) if not env_overrides else {}
    # once per tracker: its name in the table, its action space, its model's digest
    about = {t: (t if t in BASELINES else Path(t).name,
                 baseline_action_type if t in BASELINES else tracker_env_kwargs(t)[0]["action_type"],
                 model_digest(t)) for t in dict.fromkeys(trackers)}
    layout = (list(dict.fromkeys(about[t][:2] for t in trackers)), list(targets))
    jobs = [(t, c) for t in trackers for c in targets]
    found: dict[int, dict] = {}  # job index -> cell
    pending = []
    for i, (tracker, column) in enumerate(jobs):
        setup, target = _column(column, target_setup)
        n = (tracker_episodes or {}).get(tracker, episodes)
        key = _key(tracker, about[tracker][1], setup, target, n, seed_start, about[tracker][2])
        if key in cache:
            found[i] = _cell(tracker, about[tracker], column, setup, target, cache[key], reused=True)
        elif compute:
            pending.append((i, tracker, column, setup, target, n))

    def cells() -> list[dict]:
        return [found[i] for i in sorted(found)]

    for i, tracker, column, setup, target, n in progress_bar(pending, desc="matrix", unit="cell", enabled=progress):
        _, action_type, digest = about[tracker]
        result = {**evaluate(tracker, setup, n, seed_start, processes, action_type, env_overrides, target,
                             progress=progress), "model_digest": digest}
        found[i] = _cell(tracker, about[tracker], column, setup, target, result, reused=False)
        if out is not None:  # every cell known so far, the reused ones of later jobs too: a stop loses none
            write_matrix(cells(), out, episodes, seed_start, layout)
    if out is not None:  # every row and column asked for, also those without a cell (compute=False)
        write_matrix(cells(), out, episodes, seed_start, layout)
    return cells()


def _cell(tracker: str, about: tuple[str, str, str | None], column: str, setup: str, target: str | None,
          result: dict, reused: bool) -> dict:
    """One cell of the matrix from an evaluation result (or a reused cell)."""
    name, action_type, _ = about
    return {
        "tracker": name, "tracker_spec": tracker, "action_type": action_type, "column": column,
        "target": target_label(target), "setup": setup, "reused": reused,
        **{k: result[k] for k in COLUMNS if k in result and k not in ("tracker", "target", "setup", "action_type")},
    }


def to_markdown(cells: list[dict], episodes: int, layout: tuple[list, list] | None = None) -> str:
    """The table; ``layout`` = (rows as (tracker, action type), columns) to show, by default those
    of the cells."""
    rows = list(dict.fromkeys((c["tracker"], c["action_type"]) for c in cells))
    columns = list(dict.fromkeys(c["column"] for c in cells))
    if layout is not None:
        rows, columns = list(layout[0]), list(layout[1])
    names = {column: column for column in columns}
    names.update({c["column"]: (c["column"] if c["column"] in SETUPS else f"{c['target']} (in {c['setup']})")
                  for c in cells})
    out = [f"Steps per episode (max 1000) / mean distance error (m) / lost rate; {episodes} fixed-seed episodes "
           "per cell; steps and distance: mean ± 95 % CI (normal approximation), lost rate: [95 % Wilson "
           "interval].", "",
           "| tracker | " + " | ".join(names[c] for c in columns) + " |",
           "|---|" + "---|" * len(columns)]
    for tracker, action_type in rows:
        line = [f"{tracker} ({action_type})" if tracker in BASELINES else tracker]
        for column in columns:
            cell = next((c for c in cells if (c["tracker"], c["action_type"], c["column"]) ==
                         (tracker, action_type, column)), None)
            if cell is None:
                line.append("-")
                continue
            text = " / ".join((mean_with_ci95(cell, "steps_per_episode", 0),
                               mean_with_ci95(cell, "distance_error_m", 3), _lost_rate(cell)))
            line.append(text if int(cell["episodes"]) == episodes else f"{text} ({cell['episodes']} episodes)")
        out.append("| " + " | ".join(line) + " |")
    return "\n".join(out) + "\n"


def _lost_rate(cell: dict) -> str:
    """The lost rate with its 95 % Wilson interval, which stays inside [0, 1] at rates of 0 and 1."""
    episodes = int(cell["episodes"])
    lost = round(cell["lost_rate"] * episodes)
    if abs(lost - cell["lost_rate"] * episodes) > 1e-6:  # not a share of whole episodes (a mean over a team)
        return mean_with_ci95(cell, "lost_rate", 2)
    low, high = wilson_ci95(lost, episodes)
    return f"{cell['lost_rate']:.2f} [{low:.2f}, {high:.2f}]"


def mean_with_ci95(cell: dict, name: str, digits: int) -> str:
    """``cell[name]`` to ``digits`` decimals, with `` ± cell[name_ci95]`` where the cell has one."""
    ci = cell.get(f"{name}_ci95")
    return f"{cell[name]:.{digits}f}" + (f" ± {ci:.{digits}f}" if ci is not None else "")


def write_matrix(cells: list[dict], out: Path, episodes: int, seed_start: int,
                 layout: tuple[list, list] | None = None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "matrix.json", {"episodes": episodes, "seed_start": seed_start, "commit": git_commit(),
                                            "cells": cells})
    write_text_atomic(out / "matrix.md", to_markdown(cells, episodes, layout))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=["column", "reused", *COLUMNS], extrasaction="ignore")
    writer.writeheader()
    writer.writerows(cells)
    write_text_atomic(out / "matrix.csv", buffer.getvalue())

"""The paper's Tables II-VI, our numbers beside the paper's, plus baselines and the
discrete agent on the obstacle setup (which the paper does not give).

Each table is a (setup, action type); its rows are the shipped trackers for the three
rewards (``TRACKERS/setup1_<action>_<reward>``, trained on setup 1 as in the paper) and
the baselines (random, privileged, passive, and the CSRT and KCF visual trackers).
Written to ``OUT/tables.md``, ``OUT/tables.csv`` and ``OUT/tables.json``, each
atomically, after every row: an interrupted run keeps the rows it finished, and
``resume=True`` skips the rows already in ``OUT/tables.json`` that were made with the
same episodes, seeds and overrides.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from pz_activetrack.exceptions import ConfigError
from pz_activetrack.tools.atomic import write_json_atomic, write_text_atomic
from pz_activetrack.tools.cli import progress_bar
from pz_activetrack.tools.runs import git_commit

from .metrics import mean_ci95_t
from .paper import CITATION, PAPER_TABLES
from .runner import BASELINES, EVAL_SEED_START, evaluate

REWARDS = ("negative", "hint", "td")
REWARD_NAMES = {"negative": "Negative of error", "hint": "Hint-based", "td": "Proposed (TD)"}
BASELINE_NAMES = {"random": "Random (baseline)", "privileged": "Privileged PI (baseline)",
                  "passive": "Passive: colour blob + PI (baseline)", "csrt": "Passive: CSRT tracker + PI (baseline)",
                  "kcf": "Passive: KCF tracker + PI (baseline)"}
# table id -> (setup, action type); "VI-discrete" is ours only
TABLES = {**{k: (v[0], v[1]) for k, v in PAPER_TABLES.items()}, "VI-discrete": ("obstacles", "discrete")}
COLUMNS = ["table", "setup", "action_type", "row", "episodes", "distance_error_m", "distance_error_m_ci95",
           "steps_per_episode", "steps_per_episode_ci95", "angle_error_rad", "angle_error_rad_ci95", "lost_rate",
           "success_rate", "return", "return_ci95", "paper_distance_error_m", "paper_steps_per_episode"]


def table_jobs(tables: list[str] | None = None, rows: list[str] | None = None) -> list[tuple[str, str]]:
    unknown = sorted(set(tables or ()) - set(TABLES))
    if unknown:
        raise ConfigError(f"unknown tables {unknown}; choose from {list(TABLES)}")
    unknown = sorted(set(rows or ()) - {*REWARDS, *BASELINES})
    if unknown:
        raise ConfigError(f"unknown rows {unknown}; choose from {[*REWARDS, *BASELINES]}")
    return [(t, r) for t in TABLES if tables is None or t in tables for r in (*REWARDS, *BASELINES)
            if rows is None or r in rows]


SEED_METRICS = ("distance_error_m", "steps_per_episode", "angle_error_rad", "lost_rate", "success_rate", "return")


def build_tables(trackers_dir: Path, episodes: int = 100, processes: int = 1, seed_start: int = EVAL_SEED_START,
                 env_overrides: dict | None = None, tables: list[str] | None = None, out: Path | None = None,
                 resume: bool = False, progress: bool = True, seeds: list[int] | None = None,
                 seed_episodes: int | None = None, reuse_baselines: list[Path] | None = None,
                 only_rows: list[str] | None = None) -> list[dict]:
    """Evaluate every row (or ``only_rows``: rewards and baselines by name); with ``out``,
    write the tables after each row (see module docstring).

    With ``seeds``, a reward's row is the training seeds' trackers
    ``TRACKERS/setup1_<action>_<reward>_seed<k>``: the first seed evaluated on ``episodes``
    episodes, the others on ``seed_episodes``; the row shows the mean over seeds of the
    per-seed means with a 95 % CI over seeds (Student's t), and ``per_seed`` keeps each
    seed's results. Baseline rows already in ``reuse_baselines`` files (same table,
    episodes and seeds) are taken from there: the baselines do not depend on training.
    """
    run_info = {"episodes": episodes, "seed_start": seed_start, "env_overrides": env_overrides or {},
                "seeds": list(seeds) if seeds else None, "seed_episodes": seed_episodes}
    done: dict[tuple[str, str], dict] = {}
    if resume and out is not None and (out / "tables.json").is_file():
        previous = json.loads((out / "tables.json").read_text())
        if {k: previous.get(k) for k in run_info} == run_info:
            done = {(r["table"], r["row"]): r for r in previous["rows"]}
    baselines = _baseline_rows(reuse_baselines or [], episodes, seed_start) if not env_overrides else {}
    rows = []
    for table, row in progress_bar(table_jobs(tables, only_rows), desc="tables", unit="row", enabled=progress):
        taken = done.get((table, row)) or (baselines.get((table, row)) if row in BASELINES else None)
        rows.append(taken or _evaluate_row(table, row, trackers_dir, episodes, processes, seed_start, env_overrides,
                                           seeds, seed_episodes, progress))
        if out is not None:  # after every row, evaluated or taken over, so a resumed run's files are whole
            write_tables(rows, out, episodes, run_info)
    return rows


def _evaluate_row(table: str, row: str, trackers_dir: Path, episodes: int, processes: int, seed_start: int,
                  env_overrides: dict | None, seeds: list[int] | None, seed_episodes: int | None,
                  progress: bool) -> dict:
    """One table row: a baseline, the shipped tracker of a reward, or a reward over training seeds."""
    setup, action_type = TABLES[table]
    if row in BASELINES or not seeds:
        tracker = row if row in BASELINES else str(trackers_dir / f"setup1_{action_type}_{row}")
        result = evaluate(tracker, setup, episodes, seed_start, processes, action_type, env_overrides,
                          progress=progress)
    else:
        tracker = str(trackers_dir / f"setup1_{action_type}_{row}_seed*")
        result = _over_seeds(trackers_dir, action_type, row, setup, seeds, episodes, seed_episodes or episodes,
                             seed_start, processes, env_overrides, progress)
    paper = PAPER_TABLES[table][2].get(row) if table in PAPER_TABLES else None
    return {
        "table": table, "setup": setup, "action_type": action_type, "row": row, "tracker": tracker,
        **{k: v for k, v in result.items() if k not in ("per_episode", "tracker", "setup")},
        "paper_distance_error_m": paper[0] if paper else None,
        "paper_steps_per_episode": paper[1] if paper else None,
        "per_episode": result.get("per_episode"),
    }


def _over_seeds(trackers_dir: Path, action_type: str, reward: str, setup: str, seeds: list[int], episodes: int,
                seed_episodes: int, seed_start: int, processes: int, env_overrides: dict | None,
                progress: bool) -> dict:
    """One row over training seeds: per-seed results and their mean with a t CI."""
    per_seed = []
    for i, seed in enumerate(seeds):
        tracker = str(trackers_dir / f"setup1_{action_type}_{reward}_seed{seed}")
        result = evaluate(tracker, setup, episodes if i == 0 else seed_episodes, seed_start, processes, action_type,
                          env_overrides, progress=progress)
        per_seed.append({"seed": seed, **{k: v for k, v in result.items() if k not in ("setup",)}})
    row: dict = {"episodes": [s["episodes"] for s in per_seed], "per_seed": per_seed}
    for name in SEED_METRICS:
        row[name], row[f"{name}_ci95"] = mean_ci95_t([s[name] for s in per_seed])
    return row


def _baseline_rows(paths: list[Path], episodes: int, seed_start: int) -> dict[tuple[str, str], dict]:
    rows = {}
    for path in paths:
        data = json.loads(Path(path).read_text())
        if data.get("episodes") == episodes and data.get("seed_start", EVAL_SEED_START) == seed_start and not data.get(
                "env_overrides"):
            rows.update({(r["table"], r["row"]): r for r in data["rows"] if r["row"] in BASELINES})
    return rows


def td_verdict(part: list[dict]) -> str:
    """Whether the TD reward gives the lowest distance error in one table, judged on the
    rows' 95 % CIs (over seeds when the rows have several): confirmed, refuted, or not
    separable."""
    by_row = {r["row"]: r for r in part if r["row"] in REWARDS}
    if set(by_row) != set(REWARDS):
        return ""
    td = by_row["td"]
    others = [by_row[r] for r in REWARDS if r != "td"]

    def bounds(r):
        ci = r.get("distance_error_m_ci95") or 0.0
        return r["distance_error_m"] - ci, r["distance_error_m"] + ci

    td_low, td_high = bounds(td)
    if all(td_high < bounds(o)[0] for o in others):
        verdict = "confirmed (TD's CI lies below both other rewards')"
    elif any(bounds(o)[1] < td_low for o in others):
        verdict = "refuted (another reward's CI lies below TD's)"
    else:
        verdict = "not separable (the CIs overlap)"
    values = ", ".join(f"{REWARD_NAMES[r]} {_fmt(by_row[r]['distance_error_m'], by_row[r]['distance_error_m_ci95'], 3)}"
                       for r in REWARDS)
    return f"The paper's claim \"TD gives the lowest distance error\": {verdict}; {values} m."


def _fmt(value, ci, digits: int) -> str:
    if value is None:
        return "-"
    if ci is None:  # a single episode
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f} ± {ci:.{digits}f}"


def to_markdown(rows: list[dict], episodes: int, commit: str | None = None) -> str:
    # ``commit`` is recorded in tables.json only: the Markdown is included in the docs, which name no commits
    out = [f"Our numbers: {episodes} episodes per row, fixed seeds, deterministic actions, mean ± 95 % CI. "
           f"Paper: {CITATION}.", ""]
    seeded = next((r for r in rows if r.get("per_seed")), None)
    if seeded:
        counts = ", ".join(str(n) for n in seeded["episodes"])
        out[0:1] = [f"Our numbers: fixed seeds, deterministic actions. Rows of the rewards: the mean over "
                    f"{len(seeded['per_seed'])} training seeds of each seed's mean ({counts} episodes per seed), "
                    f"with a 95 % CI over seeds (Student's t); baselines: {episodes} episodes, mean ± 95 % CI."
                    f" Paper: {CITATION}."]
    for table in dict.fromkeys(r["table"] for r in rows):
        part = [r for r in rows if r["table"] == table]
        setup, action_type = part[0]["setup"], part[0]["action_type"]
        ours = " (ours only: the paper has no such table)" if table not in PAPER_TABLES else ""
        out += [f"### Table {table}: {setup}, {action_type} agent{ours}", "",
                "| reward / tracker | distance error (m) | steps per episode | angle error (rad) | lost rate | "
                "paper distance error (m) | paper steps |", "|---|---|---|---|---|---|---|"]
        for r in part:
            name = REWARD_NAMES.get(r["row"]) or BASELINE_NAMES.get(r["row"], r["row"])
            if r.get("per_seed"):
                name += f" ({len(r['per_seed'])} seeds)"
            out.append(
                f"| {name} | {_fmt(r['distance_error_m'], r['distance_error_m_ci95'], 3)} | "
                f"{_fmt(r['steps_per_episode'], r['steps_per_episode_ci95'], 0)} | "
                f"{_fmt(r['angle_error_rad'], r['angle_error_rad_ci95'], 3)} | {r['lost_rate']:.2f} | "
                f"{_fmt(r['paper_distance_error_m'], None, 3)} | {_fmt(r['paper_steps_per_episode'], None, 0)} |")
        verdict = td_verdict(part)
        out += ["", verdict] if verdict else []
        out.append("")
    return "\n".join(out)


def write_tables(rows: list[dict], out: Path, episodes: int, run_info: dict | None = None) -> None:
    # optional dependency: the train extra (torch): the tables record the learned trackers' inference settings
    from pz_activetrack.policies.portable_inference import inference_environment

    out.mkdir(parents=True, exist_ok=True)
    commit = git_commit()
    info = {"episodes": episodes, **(run_info or {}), "commit": commit, "citation": CITATION,
            "inference": inference_environment()}
    write_json_atomic(out / "tables.json", {**info, "rows": rows})
    write_text_atomic(out / "tables.md", to_markdown(rows, episodes, commit))
    write_text_atomic(out / "tables.csv", _csv(rows))


def _csv(rows: list[dict]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()

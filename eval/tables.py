"""The paper's Tables II-VI, our numbers beside the paper's, plus baselines and the
discrete agent on the obstacle setup (which the paper does not give).

Each table is a (setup, action type); its rows are the shipped trackers for the three
rewards (``TRACKERS/setup1_<action>_<reward>``, trained on setup 1 as in the paper) and
the baselines (random, privileged, passive). Written to ``OUT/tables.md``,
``OUT/tables.csv`` and ``OUT/tables.json``, each atomically.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from pz_activetrack.atomic import write_json_atomic, write_text_atomic

from .paper import CITATION, PAPER_TABLES
from .runner import BASELINES, EVAL_SEED_START, evaluate

REWARDS = ("negative", "hint", "td")
REWARD_NAMES = {"negative": "Negative of error", "hint": "Hint-based", "td": "Proposed (TD)"}
# table id -> (setup, action type); "VI-discrete" is ours only
TABLES = {**{k: (v[0], v[1]) for k, v in PAPER_TABLES.items()}, "VI-discrete": ("obstacles", "discrete")}
COLUMNS = ["table", "setup", "action_type", "row", "distance_error_m", "distance_error_m_ci95", "steps_per_episode",
           "steps_per_episode_ci95", "lost_rate", "success_rate", "paper_distance_error_m", "paper_steps_per_episode"]


def build_tables(trackers_dir: Path, episodes: int = 100, processes: int = 1, seed_start: int = EVAL_SEED_START,
                 env_overrides: dict | None = None, tables: list[str] | None = None) -> list[dict]:
    from tqdm import tqdm

    rows = []
    wanted = [t for t in TABLES if tables is None or t in tables]
    jobs = [(t, r) for t in wanted for r in (*REWARDS, *BASELINES)]
    for table, row in tqdm(jobs, desc="tables", unit="row"):
        setup, action_type = TABLES[table]
        tracker = row if row in BASELINES else str(trackers_dir / f"setup1_{action_type}_{row}")
        result = evaluate(tracker, setup, episodes, seed_start, processes, action_type, env_overrides)
        paper = PAPER_TABLES.get(table, (None, None, {}))[2].get(row) if table in PAPER_TABLES else None
        rows.append({
            "table": table, "setup": setup, "action_type": action_type, "row": row,
            **{k: result[k] for k in COLUMNS if k in result},
            "paper_distance_error_m": paper[0] if paper else None,
            "paper_steps_per_episode": paper[1] if paper else None,
        })
    return rows


def to_markdown(rows: list[dict], episodes: int) -> str:
    out = [f"Our numbers: {episodes} episodes per row, fixed seeds, deterministic actions, mean ± 95 % CI. "
           f"Paper: {CITATION}.", ""]
    for table in dict.fromkeys(r["table"] for r in rows):
        part = [r for r in rows if r["table"] == table]
        setup, action_type = part[0]["setup"], part[0]["action_type"]
        out += [f"### Table {table}: {setup}, {action_type} agent", "",
                "| reward / tracker | distance error (m) | steps per episode | lost rate | paper distance error | "
                "paper steps |", "|---|---|---|---|---|---|"]
        for r in part:
            paper_d = "-" if r["paper_distance_error_m"] is None else f"{r['paper_distance_error_m']:.3f}"
            paper_s = "-" if r["paper_steps_per_episode"] is None else f"{r['paper_steps_per_episode']:.0f}"
            out.append(f"| {REWARD_NAMES.get(r['row'], r['row'] + ' (baseline)')} | {r['distance_error_m']:.3f} ± "
                       f"{r['distance_error_m_ci95']:.3f} | {r['steps_per_episode']:.0f} ± "
                       f"{r['steps_per_episode_ci95']:.0f} | {r['lost_rate']:.2f} | {paper_d} | {paper_s} |")
        out.append("")
    return "\n".join(out)


def write_tables(rows: list[dict], out: Path, episodes: int) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "tables.json", {"episodes": episodes, "citation": CITATION, "rows": rows})
    write_text_atomic(out / "tables.md", to_markdown(rows, episodes))
    write_text_atomic(out / "tables.csv", _csv(rows))


def _csv(rows: list[dict]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()

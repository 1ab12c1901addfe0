"""``python -m eval``: evaluate trackers (``run``) or reproduce the paper's tables (``tables``)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m eval", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="one tracker against one setup")
    run.add_argument("--tracker", required=True,
                     help="trackers/NAME, a run folder, a model.zip, or random / privileged / passive")
    run.add_argument("--setup", default="setup1", choices=["setup1", "setup2", "obstacles"])
    run.add_argument("--action-type", default="discrete", choices=["discrete", "continuous"],
                     help="for the baselines (learned trackers use their own)")
    tables = sub.add_parser("tables", help="Tables II-VI (+ discrete on obstacles) with baselines")
    tables.add_argument("--trackers", type=Path, default=Path("trackers"), help="folder of shipped trackers")
    tables.add_argument("--tables", nargs="+", default=None, help="only these tables (e.g. II III)")
    tables.add_argument("--resume", action="store_true",
                        help="keep the rows already in OUT/tables.json made with the same episodes and seeds")
    for sp in (run, tables):
        sp.add_argument("--episodes", type=int, default=100)
        sp.add_argument("--processes", type=int, default=1)
        sp.add_argument("--seed-start", type=int, default=None)
        sp.add_argument("--max-cycles", type=int, default=None, help="shorter episodes (for quick checks)")
        sp.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)

    from .runner import EVAL_SEED_START, evaluate

    seed_start = EVAL_SEED_START if args.seed_start is None else args.seed_start
    overrides = {"max_cycles": args.max_cycles} if args.max_cycles else None
    if args.command == "run":
        result = evaluate(args.tracker, args.setup, args.episodes, seed_start, args.processes, args.action_type,
                          overrides)
        summary = {k: v for k, v in result.items() if k != "per_episode"}
        if args.out:
            from pz_activetrack.atomic import write_json_atomic

            write_json_atomic(args.out, result)
        print(json.dumps(summary, indent=2))
        return 0
    from .tables import build_tables, git_commit, to_markdown

    out = args.out or Path("results/tables")
    rows = build_tables(args.trackers, args.episodes, args.processes, seed_start, overrides, args.tables, out,
                        resume=args.resume)
    print(to_markdown(rows, args.episodes, git_commit()))
    print(f"written: {out}/tables.md, tables.csv, tables.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``python -m eval``: evaluate trackers (``run``), reproduce the paper's tables
(``tables``), or the newcomer's quick look at the shipped trackers (``demo``).

    python -m eval run --tracker trackers/setup1_discrete_td --setup setup2 --videos 2 --out results/td_setup2
    python -m eval run --tracker passive --setup obstacles --target runs/adversary/model.zip
    python -m eval tables --episodes 100 --processes 2 --out results/tables
    python -m eval matrix --trackers trackers/setup1_discrete_td passive --targets setup1 setup2 targets/adversary
    python -m eval demo          # shipped setup-1 trackers, a few episodes, table + video (~5 min)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

SETUP_CHOICES = ["setup1", "setup2", "obstacles"]


def _common(sp, episodes: int, out: Path | None) -> None:
    sp.add_argument("--episodes", type=int, default=episodes, help=f"episodes per tracker (default {episodes})")
    sp.add_argument("--processes", type=int, default=1, help="worker processes (results do not depend on it)")
    sp.add_argument("--seed-start", type=int, default=None, help="first seed (default 1000000: evaluation seeds)")
    sp.add_argument("--max-cycles", type=int, default=None, help="shorter episodes (for quick checks)")
    sp.add_argument("--out", type=Path, default=out, help=f"output folder (default {out})")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m eval", description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="one tracker against one setup/target; optional videos and plots")
    run.add_argument("--tracker", required=True,
                     help="trackers/NAME, a run folder, a model.zip, or random / privileged / passive")
    run.add_argument("--setup", default="setup1", choices=SETUP_CHOICES, help="world and default target")
    run.add_argument("--target", default=None,
                     help="target instead of the setup's: constant / switching / obstacle_course, module:Class, "
                          "or a saved model.zip (or its folder)")
    run.add_argument("--action-type", default="discrete", choices=["discrete", "continuous"],
                     help="for the baselines (learned trackers use their own)")
    run.add_argument("--videos", type=int, default=0,
                     help="MP4 + trajectory and error plots of the N worst episodes (fewest steps, then largest "
                          "distance error)")
    run.add_argument("--video-seeds", type=int, nargs="*", default=[], help="MP4 + plots of these seeds too")
    _common(run, 100, None)
    tables = sub.add_parser("tables", help="Tables II-VI (+ discrete on obstacles) with baselines")
    tables.add_argument("--trackers", type=Path, default=Path("trackers"), help="folder of shipped trackers")
    tables.add_argument("--tables", nargs="+", default=None, help="only these tables (e.g. II III)")
    tables.add_argument("--resume", action="store_true",
                        help="keep the rows already in OUT/tables.json made with the same episodes and seeds")
    _common(tables, 100, Path("results/tables"))
    matrix = sub.add_parser("matrix", help="every tracker against every target (scripted setups, learned targets)")
    matrix.add_argument("--trackers", nargs="+", required=True, help="tracker specs (folders, baselines)")
    matrix.add_argument("--targets", nargs="+", default=["setup1", "setup2", "obstacles"],
                        help="columns: setup names, or target specs (e.g. a model.zip) played in --target-setup")
    matrix.add_argument("--target-setup", default="setup1", choices=SETUP_CHOICES,
                        help="world for the non-setup targets")
    matrix.add_argument("--baseline-action-type", default="discrete", choices=["discrete", "continuous"])
    matrix.add_argument("--reuse", type=Path, nargs="*", default=[],
                        help="tables.json / matrix.json files whose cells (same episodes and seeds) are reused")
    _common(matrix, 100, Path("results/matrix"))
    demo = sub.add_parser("demo", help="shipped setup-1 trackers on setup 1: Tables II/III and one video")
    demo.add_argument("--trackers", type=Path, default=Path("trackers"), help="folder of shipped trackers")
    demo.add_argument("--video-tracker", default="setup1_discrete_td", help="which shipped tracker to film")
    _common(demo, 5, Path("demo_output"))
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from .runner import EVAL_SEED_START

    if args.episodes < 1:
        raise SystemExit("--episodes must be >= 1")
    seed_start = EVAL_SEED_START if args.seed_start is None else args.seed_start
    overrides = {"max_cycles": args.max_cycles} if args.max_cycles else None
    if args.command == "run":
        return _run(args, seed_start, overrides)
    if args.command == "matrix":
        from .matrix import build_matrix
        from .matrix import to_markdown as matrix_markdown

        cells = build_matrix(args.trackers, args.targets, args.episodes, args.processes, seed_start,
                             args.target_setup, args.baseline_action_type, overrides, args.reuse, args.out)
        print(matrix_markdown(cells, args.episodes))
        print(f"written: {args.out}/matrix.md, matrix.csv, matrix.json")
        return 0
    from .tables import build_tables, git_commit, to_markdown

    if args.command == "tables":
        rows = build_tables(args.trackers, args.episodes, args.processes, seed_start, overrides, args.tables,
                            args.out, resume=args.resume)
        print(to_markdown(rows, args.episodes, git_commit()))
        print(f"written: {args.out}/tables.md, tables.csv, tables.json")
        return 0
    # demo: the README's main command
    rows = build_tables(args.trackers, args.episodes, args.processes, seed_start, overrides, ["II", "III"],
                        args.out)
    media = _media(str(args.trackers / args.video_tracker), "setup1", [seed_start], args.out, "discrete",
                   overrides, None)
    from pz_activetrack.atomic import write_json_atomic

    write_json_atomic(args.out / "video.json", media[0])
    print(to_markdown(rows, args.episodes, git_commit()))
    print(f"written: {args.out}/tables.md (+ .csv, .json), {media[0]['video']} (+ video.json) and its "
          "trajectory/error plots")
    return 0


def _run(args, seed_start: int, overrides: dict | None) -> int:
    from pz_activetrack.atomic import write_json_atomic

    from .runner import evaluate

    result = evaluate(args.tracker, args.setup, args.episodes, seed_start, args.processes, args.action_type,
                      overrides, args.target, progress=True)
    worst = sorted(result["per_episode"], key=lambda e: (e["steps"], -e["distance_error_m"]))[: args.videos]
    seeds = list(dict.fromkeys([e["seed"] for e in worst] + list(args.video_seeds)))
    if seeds and args.out is None:
        raise SystemExit("--videos / --video-seeds need --out (the folder for the MP4 and PNG files)")
    if seeds:
        result["media"] = _media(args.tracker, args.setup, seeds, args.out, args.action_type, overrides, args.target)
    if args.out:
        write_json_atomic(args.out / "result.json", result)
    print(json.dumps({k: v for k, v in result.items() if k != "per_episode"}, indent=2))
    return 0


def _media(tracker, setup, seeds, out: Path, action_type, overrides, target) -> list[dict]:
    from .plots import plot_errors, plot_trajectory
    from .targets import target_label
    from .video import record_episode

    media = []
    for seed in seeds:
        stem = out / f"{Path(tracker).name}_{setup}_seed{seed}"
        episode = record_episode(tracker, setup, seed, f"{stem}.mp4", action_type, overrides, target, progress=True)
        trace = episode.pop("trace")
        against = setup if target is None else f"{target_label(target)} (in {setup})"
        title = f"{Path(tracker).name} vs {against}, seed {seed}: {episode['steps']} steps"
        plot_trajectory(trace, f"{stem}_trajectory.png", title)
        plot_errors(trace, f"{stem}_errors.png", title)
        media.append({**episode, "trajectory_png": f"{stem}_trajectory.png", "errors_png": f"{stem}_errors.png"})
    return media


if __name__ == "__main__":
    sys.exit(main())

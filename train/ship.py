"""Promote a training run to a shipped tracker: ``python -m train.ship RUN NAME``.

Copies the run's ``model.zip`` (with the Adam moments dropped, which only training needs),
``config.json``, ``episodes.csv`` and ``learning_curve.png`` to ``trackers/NAME/``,
evaluates the model there on ``--episodes`` fixed-seed episodes (provisional metric,
:mod:`train.evaluate`) into ``trackers/NAME/eval.json``, and rewrites the table
``trackers/README.md`` from every shipped tracker's ``eval.json``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TRACKERS = ROOT / "trackers"


def copy_without_optimizer(src: Path, dst: Path) -> None:
    """Save the model of ``src`` to ``dst`` with an empty optimizer state (the Adam
    moments are two thirds of the file); it loads and acts the same, and a training
    resumed from it starts with fresh moments."""
    from .ppo import TrackerPPO
    from .run import save_model_atomic

    model = TrackerPPO.load(src, device="cpu")
    model.policy.optimizer.state.clear()
    save_model_atomic(model, dst)


def table() -> str:
    rows = ["| tracker | action | reward | gamma | training steps | steps / episode (95% CI) | "
            "distance error m (95% CI) | lost rate |", "|---|---|---|---|---|---|---|---|"]
    for folder in sorted(TRACKERS.glob("*/eval.json")):
        e = json.loads(folder.read_text())
        c = json.loads((folder.parent / "config.json").read_text())
        t = c["train"]
        rows.append(
            f"| {folder.parent.name} | {t['action_type']} | {t['reward']} | {t['gamma']} | "
            f"{c.get('result', {}).get('timesteps', '?')} | {e['steps_per_episode']:.0f} ± "
            f"{e['steps_per_episode_ci95']:.0f} | {e['distance_error_m']:.3f} ± {e['distance_error_m_ci95']:.3f} | "
            f"{e['lost_rate']:.2f} |")
    return "\n".join(rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m train.ship", description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, nargs="?", help="run folder written by python -m train")
    p.add_argument("name", nargs="?", help="name under trackers/")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--table-only", action="store_true", help="only rewrite trackers/README.md")
    args = p.parse_args(argv)
    from pz_activetrack.atomic import write_json_atomic

    from .evaluate import evaluate

    if not args.table_only:
        if args.run is None or args.name is None:
            p.error("RUN and NAME are required (or --table-only)")
        dst = TRACKERS / args.name
        dst.mkdir(parents=True, exist_ok=True)
        copy_without_optimizer(args.run / "model.zip", dst / "model.zip")
        for name in ("config.json", "episodes.csv", "learning_curve.png"):
            if (args.run / name).exists():
                shutil.copyfile(args.run / name, dst / name)
        write_json_atomic(dst / "eval.json", evaluate(dst, args.episodes))
    header = (TRACKERS / "HEADER.md").read_text() if (TRACKERS / "HEADER.md").exists() else ""
    (TRACKERS / "README.md").write_text(header + table())
    print(table())
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Evaluate a training run on its own setup: ``python -m train.evaluate RUN_DIR --episodes 100``.

A thin front end of :func:`eval.runner.evaluate` for run folders (used by the sweep and
by ``train.ship``): deterministic actions on fixed seeds (``seed_start + i``) in the env
rebuilt from the run's ``config.json``; the paper's mean distance error |d - s| (m) and
control steps per episode (max 1000), with 95 % confidence intervals, plus the mean
angle error, lost and success rates and the return.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from eval.runner import EVAL_SEED_START, VALIDATION_SEED_START

__all__ = ["EVAL_SEED_START", "VALIDATION_SEED_START", "evaluate"]


def evaluate(run: str | Path, episodes: int = 100, seed_start: int = EVAL_SEED_START,
             setup: str | None = None) -> dict:
    """Aggregate metrics of a run's model (see :func:`eval.runner.evaluate`), on the run's
    training setup unless ``setup`` is given."""
    from eval.runner import evaluate as run_evaluation

    from .config import TrainConfig

    run = Path(run)
    config_path = (run if run.is_dir() else run.parent) / "config.json"
    if not config_path.exists():
        raise FileNotFoundError(f"no config.json beside {run}: evaluate a folder written by `python -m train`")
    cfg = TrainConfig.load(config_path)
    result = run_evaluation(str(run), setup or cfg.setup, episodes, seed_start)
    result.pop("per_episode")
    return {**result, "run": str(run), "episodes": episodes}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m train.evaluate", description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="run folder (with model.zip and config.json) or a model.zip")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed-start", type=int, default=EVAL_SEED_START)
    p.add_argument("--setup", default=None, help="evaluate on another setup than the training one")
    p.add_argument("--out", type=Path, default=None, help="also write the result as JSON here")
    args = p.parse_args(argv)
    result = evaluate(args.run, args.episodes, args.seed_start, args.setup)
    if args.out:
        from pz_activetrack.atomic import write_json_atomic

        write_json_atomic(args.out, result)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

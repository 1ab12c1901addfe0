"""Provisional evaluation of a trained tracker (the eval issue will supersede it):
``python -m train.evaluate RUN_DIR --episodes 100``.

Runs the model deterministically on fixed seeds (``seed_start``, ``seed_start + 1``, ...)
in the env rebuilt from the run's ``config.json`` and reports, as the paper does, the
mean distance error |d - s| over each episode (m) and the control steps per episode
(max 1000, early end when the target is lost), with 95 % confidence intervals
(normal approximation), plus the mean angle error and the lost rate.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

EVAL_SEED_START = 1_000_000  # evaluation seeds: disjoint from training and validation
VALIDATION_SEED_START = 500_000


def load_run(run: str | Path):
    from .config import TrainConfig
    from .ppo import TrackerPPO

    run = Path(run)
    model_path = run / "model.zip" if run.is_dir() else run
    config_path = model_path.parent / "config.json"
    if not config_path.exists():
        raise FileNotFoundError(f"no config.json beside {model_path}: evaluate a folder written by `python -m train`")
    cfg = TrainConfig.load(config_path)
    return cfg, TrackerPPO.load(model_path, device="cpu")


def mean_ci(values) -> tuple[float, float]:
    """Mean and half-width of its 95 % confidence interval."""
    values = np.asarray(values, dtype=float)
    if len(values) < 2:
        return float(values.mean()), float("nan")
    return float(values.mean()), float(1.96 * values.std(ddof=1) / math.sqrt(len(values)))


def evaluate(run: str | Path, episodes: int = 100, seed_start: int = EVAL_SEED_START, setup: str | None = None,
             progress: bool = True) -> dict:
    from tqdm import tqdm

    from .envs import make_tracker_parallel_env

    cfg, model = load_run(run)
    env = make_tracker_parallel_env(setup or cfg.setup, cfg.env_kwargs(), cfg.frame_stack)
    steps, distance, angle, lost = [], [], [], []
    for episode in tqdm(range(episodes), desc="evaluate", unit="episode", disable=not progress):
        obs, _ = env.reset(seed=seed_start + episode)
        n, d, a, was_lost = 0, 0.0, 0.0, False
        while env.agents:
            action, _ = model.predict(obs["tracker_0"], deterministic=True)
            obs, _, terms, _, infos = env.step({"tracker_0": action})
            n += 1
            d += infos["tracker_0"]["distance_error"]
            a += infos["tracker_0"]["angle_error"]
            was_lost = bool(terms["tracker_0"])
        steps.append(n)
        distance.append(d / n)
        angle.append(a / n)
        lost.append(was_lost)
    env.close()
    result = {"run": str(run), "setup": setup or cfg.setup, "episodes": episodes, "seed_start": seed_start}
    for name, values in (("steps_per_episode", steps), ("distance_error_m", distance), ("angle_error_rad", angle),
                         ("lost_rate", lost)):
        mean, ci = mean_ci(values)
        result[name] = mean
        result[name + "_ci95"] = ci
    return result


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
        from pz_activetrack.demo import write_json_atomic

        write_json_atomic(args.out, result)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

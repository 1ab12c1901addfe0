"""PPO training throughput (env steps/s, updates included), 1 vs 2 processes:
``python benchmarks/train_throughput.py --steps 4000``.

Each configuration trains the default discrete TD tracker on setup 1 for ``--steps`` env
steps (after a 1000-step warm-up rollout that compiles shaders and allocates), with
``n_steps`` = 1000 in all per rollout and the paper's batch size and epochs, and reports
wall-clock env steps per second. Each configuration runs in a fresh process (SuperSuit
forks its workers, which must happen before SAPIEN's renderer exists in the parent).
Writes ``benchmarks/results/train_throughput.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

from pz_activetrack.atomic import write_json_atomic
from train.config import TrainConfig
from train.envs import make_vec_env
from train.run import build_model, seed_everything

CONFIGS = [  # (label, n_envs, n_cpus)
    ("1 env, 1 process", 1, 1),
    ("2 envs, 1 process", 2, 1),
    ("2 envs, 2 processes", 2, 2),
]


def measure(n_envs: int, n_cpus: int, steps: int) -> float:
    seed_everything(0)
    cfg = dataclasses.replace(TrainConfig(), n_envs=n_envs, n_cpus=n_cpus, n_steps=1000 // n_envs)
    venv = make_vec_env(cfg.setup, cfg.env_kwargs(), n_envs, n_cpus, seed=0)
    model = build_model(cfg, venv, None)
    model.learn(1000)  # warm-up: one rollout and one update
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    rate = steps / (time.perf_counter() - start)
    venv.close()
    return rate


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=4000)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/train_throughput.json"))
    args = p.parse_args()
    import subprocess
    import sys

    rows = []
    for label, n_envs, n_cpus in CONFIGS:
        code = ("import sys; sys.path.insert(0, 'benchmarks'); from train_throughput import measure; "
                f"print(measure({n_envs}, {n_cpus}, {args.steps}))")
        result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        rate = float(result.stdout.strip().splitlines()[-1])
        rows.append({"config": label, "n_envs": n_envs, "n_cpus": n_cpus, "env_steps_per_s": round(rate, 1)})
        print(f"{label}: {rate:.0f} env steps/s", flush=True)
    write_json_atomic(args.out, {"steps": args.steps, "results": rows})
    print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()

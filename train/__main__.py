"""``python -m train``: train a tracker (see ``--help``)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from .config import CNN_PRECISIONS, NORMALIZATIONS, VEC_BACKENDS, TrainConfig


def parse_args(argv: list[str] | None = None) -> tuple[TrainConfig, Path, bool, bool, dict]:
    defaults = TrainConfig()
    p = argparse.ArgumentParser(
        prog="python -m train",
        description="Train a tracker with PPO (Stable-Baselines3 through SuperSuit) on a pz-activetrack setup. "
                    "Defaults are the paper's Table I.",
    )
    p.add_argument("--setup", default=defaults.setup, choices=["setup1", "setup2", "obstacles"])
    p.add_argument("--action-type", default=defaults.action_type, choices=["discrete", "continuous"])
    p.add_argument("--reward", default=defaults.reward, choices=["negative", "hint", "td"])
    p.add_argument("--gamma", type=float, default=defaults.gamma)
    p.add_argument("--episodes", type=int, default=None, help="budget in episodes (default 100, the paper's)")
    p.add_argument("--timesteps", type=int, default=None, help="budget in env steps instead of episodes")
    p.add_argument("--seed", type=int, default=defaults.seed)
    p.add_argument("--n-envs", type=int, default=defaults.n_envs, help="parallel env copies")
    p.add_argument("--n-cpus", type=int, default=defaults.n_cpus, help="processes for the env copies")
    p.add_argument("--vec-backend", default=defaults.vec_backend, choices=VEC_BACKENDS,
                   help="env copies through SuperSuit, or as arenas in this process (renders overlapped)")
    p.add_argument("--n-steps", type=int, default=defaults.n_steps, help="steps per env per rollout")
    p.add_argument("--reward-normalization", default=defaults.reward_normalization, choices=NORMALIZATIONS)
    p.add_argument("--frame-stack", type=int, default=defaults.frame_stack)
    p.add_argument("--device", default=defaults.device, help="auto, cpu or cuda")
    p.add_argument("--torch-threads", type=int, default=defaults.torch_threads,
                   help="torch CPU threads per process (0: one per core; 1 when trainings run side by side)")
    p.add_argument("--cnn-precision", default=defaults.cnn_precision, choices=CNN_PRECISIONS,
                   help="CNN arithmetic: float32, bfloat16 (autocast; ~2x faster updates on CPUs with AMX), "
                        "or auto (bfloat16 where the device runs it in hardware)")
    p.add_argument("--checkpoint-every", type=int, default=defaults.checkpoint_every_steps, help="env steps")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/<setup>_<action>_<reward>)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in --out from its last checkpoint, with its saved configuration "
                        "(only --episodes/--timesteps may change, to extend the budget)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    a = p.parse_args(argv)
    budget = {k: v for k, v in (("episodes", a.episodes), ("timesteps", a.timesteps)) if v is not None}
    cfg = dataclasses.replace(
        defaults, setup=a.setup, action_type=a.action_type, reward=a.reward, gamma=a.gamma,
        episodes=a.episodes or defaults.episodes,
        timesteps=a.timesteps, seed=a.seed, n_envs=a.n_envs, n_cpus=a.n_cpus, n_steps=a.n_steps,
        vec_backend=a.vec_backend,
        reward_normalization=a.reward_normalization, frame_stack=a.frame_stack, device=a.device,
        torch_threads=a.torch_threads, cnn_precision=a.cnn_precision,
        checkpoint_every_steps=a.checkpoint_every,
    )
    out = a.out or Path("runs") / f"{cfg.setup}_{cfg.action_type}_{cfg.reward}"
    return cfg, out, a.resume, not a.no_progress, budget


def main(argv: list[str] | None = None) -> int:
    cfg, out, resume, progress, budget = parse_args(argv)
    from .run import train

    model = train(cfg, out, resume=resume, progress=progress, budget=budget)
    print(f"model: {model}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

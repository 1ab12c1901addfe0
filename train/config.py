"""Every training hyperparameter in one typed object, with the paper's Table I defaults.

``[paper]`` marks values from Table I / Sec. III of the paper (``shared/paper``); the
rest are our choices and say why. The config is written next to every model
(``config.json``) so that evaluation rebuilds exactly the same env and preprocessing.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

NORMALIZATIONS = ("auto", "minmax", "vecnormalize", "none")
CNN_PRECISIONS = ("float32", "bfloat16", "auto")
VEC_BACKENDS = ("supersuit", "arenas")
PAPER_GAMMA_GRID = (0.01, 0.25, 0.5, 0.75, 0.99)  # [paper] validated per reward


@dataclass
class TrainConfig:
    setup: str = "setup1"  # [paper] trackers are trained on setup 1
    action_type: str = "discrete"
    reward: str = "td"
    gamma: float = 0.99  # the paper picks from PAPER_GAMMA_GRID per reward: see `python -m train.sweep`
    episodes: int = 100  # [paper] training budget in episodes
    timesteps: int | None = None  # if set, a budget in env steps instead of episodes
    seed: int = 0
    n_envs: int = 1  # env copies (SuperSuit concat_vec_envs_v1)
    n_cpus: int = 1  # processes for those copies (0 or 1: all in this process)
    # "supersuit": the copies through SuperSuit's vector env (the paper-style pipeline);
    # "arenas": as arenas of one pz_activetrack.vector.VectorTrackingEnv in this process,
    # which overlaps their renders (same episodes; see README, Performance)
    vec_backend: str = "supersuit"
    # Steps per env per rollout. The paper updates after every episode; 1000 steps
    # (the episode length) holds at least one whole episode per update.
    n_steps: int = 1000
    batch_size: int = 64  # [paper]
    n_epochs: int = 10  # [paper] "10 update iterations"
    clip_range: float = 0.2  # [paper]
    max_grad_norm: float = 0.5  # [paper]
    actor_lr: float = 1e-4  # [paper]
    critic_lr: float = 3e-4  # [paper]
    gae_lambda: float = 0.95  # SB3's default; the paper does not say
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    # "auto" = the paper's choice: per-episode min-max normalisation of the negative and
    # TD rewards, none for the (bounded) hint reward. "vecnormalize" = SB3's running
    # return normalisation instead; "minmax"/"none" force a choice.
    reward_normalization: str = "auto"
    frame_stack: int = 1  # >1 stacks the last k camera frames (SuperSuit frame_stack_v1)
    device: str = "auto"  # "auto": CUDA when available, else CPU
    # torch CPU threads per training process (0: torch's default, one per core). One
    # training alone: 0 (the PPO update takes 4.6 s per 1000 env steps with 2 threads,
    # 8.0 s with 1 on the 2-core machines here). Two trainings side by side: 1 each (with
    # torch's default they oversubscribe the cores: ~10 env steps/s each in session 1).
    torch_threads: int = 0
    # The CNNs' arithmetic: "float32" (as the shipped trackers were trained), "bfloat16"
    # (autocast, train.network.use_bfloat16: about half the update time on CPUs with
    # AMX / AVX512-BF16), or "auto" (bfloat16 where the device runs it in hardware).
    cnn_precision: str = "float32"
    checkpoint_every_steps: int = 5000
    env_overrides: dict[str, Any] = field(default_factory=dict)  # EnvConfig fields
    # The target instead of the setup's scripted one (an eval.targets spec: a scripted
    # name, "module:Class", a saved model, or "mix:A,B,..." drawing one per episode),
    # e.g. a learned adversary mixed with the scripted setups (train/adversary.py).
    target: str | None = None
    # A tracker model.zip whose weights start this run (fine-tuning, e.g. hardening a
    # shipped tracker); same action type and network required.
    init_from: str | None = None

    def __post_init__(self) -> None:
        from pz_activetrack.config import ACTION_TYPES, REWARD_TYPES
        from pz_activetrack.setups import SETUPS

        def need(ok: bool, message: str) -> None:
            if not ok:
                raise ValueError(message)

        need(self.setup in SETUPS, f"setup must be one of {sorted(SETUPS)}, got {self.setup!r}")
        need(self.action_type in ACTION_TYPES, f"action_type must be one of {ACTION_TYPES}")
        need(self.reward in REWARD_TYPES, f"reward must be one of {REWARD_TYPES}")
        need(self.vec_backend in VEC_BACKENDS, f"vec_backend must be one of {VEC_BACKENDS}")
        need(self.cnn_precision in CNN_PRECISIONS, f"cnn_precision must be one of {CNN_PRECISIONS}")
        need(self.reward_normalization in NORMALIZATIONS, f"reward_normalization must be one of {NORMALIZATIONS}")
        need(0.0 <= self.gamma <= 1.0, f"gamma must be in [0, 1], got {self.gamma}")
        need(self.episodes >= 1, "episodes must be >= 1")
        need(self.timesteps is None or self.timesteps >= 1, "timesteps must be >= 1")
        for name in ("n_envs", "n_steps", "batch_size", "n_epochs", "frame_stack", "checkpoint_every_steps"):
            need(isinstance(getattr(self, name), int) and getattr(self, name) >= 1, f"{name} must be an int >= 1")
        need(self.n_cpus >= 0, "n_cpus must be >= 0")
        need(self.torch_threads >= 0, "torch_threads must be >= 0")
        for name in ("actor_lr", "critic_lr", "clip_range", "max_grad_norm"):
            need(math.isfinite(getattr(self, name)) and getattr(self, name) > 0, f"{name} must be > 0")

    @property
    def minmax_rewards(self) -> bool:
        """Whether rewards are min-max normalised per episode in the learner."""
        if self.reward_normalization == "auto":
            return self.reward in ("negative", "td")  # [paper] not for the hint reward
        return self.reward_normalization == "minmax"

    @property
    def vecnormalize(self) -> bool:
        return self.reward_normalization == "vecnormalize"

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for the environment (``pz_activetrack.setups.make_env``)."""
        return {"action_type": self.action_type, "reward": self.reward, **self.env_overrides}

    def world_max_cycles(self) -> int:
        """Episode length in steps of the configured env."""
        from pz_activetrack.setups import env_kwargs

        return int(env_kwargs(self.setup, **self.env_kwargs())["max_cycles"])

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown TrainConfig field(s) {unknown}")
        return cls(**data)

    @classmethod
    def load(cls, path: str | Path) -> TrainConfig:
        return cls.from_dict(json.loads(Path(path).read_text())["train"])

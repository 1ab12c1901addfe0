"""Every training hyperparameter in one typed object, with the paper's Table I defaults.

``[paper]`` marks values from Table I / Sec. III of the paper (``shared/paper``); the
rest are our choices and say why. The config is written next to every model
(``config.json``) so that evaluation rebuilds exactly the same env and preprocessing.
``python -m train`` builds its command line from this class: every field is a flag
(``--action-type``, ``--n-envs``, ...) with its docstring as help.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro

from pz_activetrack.config import ACTION_TYPES, REWARD_TYPES
from pz_activetrack.envs.setups import SETUPS, env_kwargs
from pz_activetrack.exceptions import ConfigError

DEFAULTS_FILE = Path(__file__).with_name("defaults.json")
NORMALIZATIONS = ("auto", "minmax", "vecnormalize", "none")
CNN_PRECISIONS = ("float32", "bfloat16", "auto")
VEC_BACKENDS = ("supersuit", "workers")
PROTOCOLS = ("paper", "rollout")  # train.ppo: update after every episode, or after n_steps per env
PAPER_GAMMA_GRID = (0.01, 0.25, 0.5, 0.75, 0.99)  # [paper] validated per reward

# Choices for the command line, from the registries that define them.
SetupName = Literal[tuple(SETUPS)]  # type: ignore[valid-type]
ActionTypeName = Literal[ACTION_TYPES]  # type: ignore[valid-type]
RewardName = Literal[REWARD_TYPES]  # type: ignore[valid-type]
NormalizationName = Literal[NORMALIZATIONS]  # type: ignore[valid-type]
PrecisionName = Literal[CNN_PRECISIONS]  # type: ignore[valid-type]
VecBackendName = Literal[VEC_BACKENDS]  # type: ignore[valid-type]
ProtocolName = Literal[PROTOCOLS]  # type: ignore[valid-type]


# Configs saved before a field existed were trained as these values say.
SAVED_BEFORE = {"protocol": "rollout"}


def validated_defaults() -> dict:
    """The gammas validated per (action type, reward) and the budget they were validated
    with (``train/defaults.json``, written by ``python -m experiments.sweep``)."""
    return json.loads(DEFAULTS_FILE.read_text())


@dataclass(frozen=True)
class TrainConfig:
    """PPO training of one tracker (Table I of the paper unless said otherwise)."""

    setup: SetupName = "setup1"
    """setup to train on [paper: setup 1]"""
    action_type: ActionTypeName = "discrete"
    """tracker action space: (2k+1)^2 discrete wheel-speed pairs, or 2 continuous wheel speeds"""
    reward: RewardName = "td"
    """tracker reward: negative error, hint-based, or temporal difference (the paper's proposal)"""
    gamma: float | None = None
    """discount factor (None: the gamma validated for this action type and reward by python -m
    experiments.sweep over the paper's grid 0.01-0.99, from train/defaults.json)"""
    episodes: int | None = None
    """training budget in episodes (the paper trains for 100; None with no --timesteps: the default budget in
    env steps from train/defaults.json, under which the bare command's trackers were measured to track)"""
    timesteps: int | None = None
    """training budget in env steps (wins over --episodes)"""
    protocol: ProtocolName = "rollout"
    """rollout (ours, the default: it learns within the budget, the paper's does not, docs/training.md):
    n_epochs passes over at least n_steps samples per env of whole episodes; paper: one PPO update of
    n_epochs gradient steps on batch_size samples after every episode [paper]"""
    seed: int = 0
    """seed of torch, NumPy and the env's first reset"""
    n_envs: int = 1
    """env copies stepped together"""
    n_cpus: int = 1
    """processes for those copies (0 or 1: all in this process)"""
    vec_backend: VecBackendName = "supersuit"
    """supersuit: copies through SuperSuit's vector env; workers: pz_activetrack.make_vector_env, arenas in
    --n-cpus worker processes (<= 1: one per core) with shared-memory observations (the same episodes)"""
    n_steps: int = 1000
    """rollout protocol: samples per env (of whole episodes) before an update"""
    batch_size: int = 64
    """minibatch size [paper]"""
    n_epochs: int = 10
    """update iterations [paper: 10]: gradient steps per episode (paper protocol), passes over the
    samples (rollout protocol)"""
    clip_range: float = 0.2
    """PPO clip parameter [paper]"""
    max_grad_norm: float = 0.5
    """gradient norm clipping [paper]"""
    actor_lr: float = 1e-4
    """actor learning rate [paper]"""
    critic_lr: float = 3e-4
    """critic learning rate [paper]"""
    gae_lambda: float = 0.95
    """GAE lambda (SB3's default; the paper does not say)"""
    ent_coef: float = 0.0
    """entropy bonus coefficient"""
    vf_coef: float = 0.5
    """value loss coefficient"""
    reward_normalization: NormalizationName = "auto"
    """auto: the paper's per-episode min-max normalisation of the negative and TD rewards, none for the
    bounded hint reward; vecnormalize: SB3's running return normalisation instead; minmax/none force it"""
    frame_stack: int = 1
    """stack the last k camera frames (SuperSuit frame_stack_v1) when > 1"""
    device: str = "auto"
    """torch device: auto (CUDA when available, else CPU), cpu or cuda"""
    torch_threads: int = 0
    """torch CPU threads per training process (0: one per core; 1 for trainings side by side, which
    otherwise oversubscribe the cores)"""
    cnn_precision: PrecisionName = "auto"
    """CNN arithmetic while training: auto (bfloat16 where the device runs it in hardware: CPUs with AMX /
    AVX512-BF16, recent GPUs; else float32); bfloat16 (autocast); float32. Evaluation computes in float32"""
    checkpoint_every_steps: Annotated[int, tyro.conf.arg(aliases=("--checkpoint-every",))] = 5000
    """env steps between atomic checkpoints"""
    env_overrides: tyro.conf.Suppress[dict[str, Any]] = field(default_factory=dict)
    """EnvConfig fields that differ from the setup's (not on the command line)"""
    target: str | None = None
    """target instead of the setup's scripted one: a scripted name, module:Class, a saved model, or
    mix:A,B,... drawing one per episode (pz_activetrack.policies.targets)"""
    init_from: str | None = None
    """a tracker model.zip whose weights start this run (same action type and network)"""

    def __post_init__(self) -> None:
        def need(ok: bool, message: str) -> None:
            if not ok:
                raise ConfigError(message)

        need(self.setup in SETUPS, f"setup must be one of {sorted(SETUPS)}, got {self.setup!r}")
        need(self.action_type in ACTION_TYPES, f"action_type must be one of {ACTION_TYPES}")
        need(self.reward in REWARD_TYPES, f"reward must be one of {REWARD_TYPES}")
        need(self.vec_backend in VEC_BACKENDS, f"vec_backend must be one of {VEC_BACKENDS}")
        need(self.cnn_precision in CNN_PRECISIONS, f"cnn_precision must be one of {CNN_PRECISIONS}")
        need(self.reward_normalization in NORMALIZATIONS, f"reward_normalization must be one of {NORMALIZATIONS}")
        need(self.gamma is None or 0.0 <= self.gamma <= 1.0, f"gamma must be in [0, 1], got {self.gamma}")
        need(self.episodes is None or self.episodes >= 1, f"episodes must be >= 1, got {self.episodes}")
        need(self.protocol in PROTOCOLS, f"protocol must be one of {PROTOCOLS}, got {self.protocol!r}")
        need(self.timesteps is None or self.timesteps >= 1, f"timesteps must be >= 1, got {self.timesteps}")
        for name in ("n_envs", "n_steps", "batch_size", "n_epochs", "frame_stack", "checkpoint_every_steps"):
            need(isinstance(getattr(self, name), int) and getattr(self, name) >= 1,
                 f"{name} must be an int >= 1, got {getattr(self, name)!r}")
        need(self.n_cpus >= 0, f"n_cpus must be >= 0, got {self.n_cpus}")
        need(self.torch_threads >= 0, f"torch_threads must be >= 0, got {self.torch_threads}")
        for name in ("actor_lr", "critic_lr", "clip_range", "max_grad_norm"):
            need(math.isfinite(getattr(self, name)) and getattr(self, name) > 0,
                 f"{name} must be > 0, got {getattr(self, name)}")

    def resolved(self) -> TrainConfig:
        """This config with the validated defaults filled in: ``gamma`` for its action type
        and reward, and the budget when neither episodes nor timesteps is given."""
        defaults = validated_defaults()
        gamma = self.gamma if self.gamma is not None else defaults["gammas"][f"{self.action_type}/{self.reward}"]
        timesteps = self.timesteps
        if timesteps is None and self.episodes is None:
            timesteps = int(defaults["budget_timesteps"])
        return dataclasses.replace(self, gamma=float(gamma), timesteps=timesteps)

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
        """Keyword arguments for the environment (``pz_activetrack.envs.setups.make_env``)."""
        return {"action_type": self.action_type, "reward": self.reward, **self.env_overrides}

    def world_max_cycles(self) -> int:
        """Episode length in steps of the configured env."""
        return int(env_kwargs(self.setup, **self.env_kwargs())["max_cycles"])

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """A saved config; fields it predates get the values that reproduce how it was
        trained (:data:`SAVED_BEFORE`)."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ConfigError(f"unknown TrainConfig field(s) {unknown}")
        return cls(**{**SAVED_BEFORE, **data})

    @classmethod
    def load(cls, path: str | Path) -> TrainConfig:
        return cls.from_dict(json.loads(Path(path).read_text())["train"])

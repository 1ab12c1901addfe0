"""Policies that run saved models, for swapping a learned agent in with one line.

>>> from pz_activetrack.policies.sb3 import SB3Policy
>>> target = SB3Policy("runs/adversary/model.zip")              # deterministic by default
>>> env = PolicyAgentWrapper(pz_activetrack.parallel_env(), "target_0", target)

``SB3Policy`` follows the :class:`scripted_targets.Policy` protocol. Its deterministic
actions are computed in float64 (:mod:`pz_activetrack.policies.portable_inference`), so that they
are the same on every CPU. The checkpoint is a
Stable-Baselines3 ``.zip`` (PPO by default; ``algo`` names another SB3 class). Image
observations in (H, W, C) order are transposed by SB3 itself, as during training.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import CheckpointError


class SB3Policy:
    """Actions from a saved Stable-Baselines3 model (see module docstring)."""

    def __init__(self, path: str | Path, deterministic: bool = True, algo: str = "PPO",
                 device: str = "auto", observation_space=None, action_space=None) -> None:
        # Stable-Baselines3 is an optional dependency (the "train" extra): the env
        # itself does not need it.
        import stable_baselines3

        self.path = Path(path)
        self.deterministic = deterministic
        if not self.path.is_file():
            raise CheckpointError(
                f"no model at {self.path}: pass the .zip written by training (e.g. runs/<name>/model.zip)"
            )
        cls = getattr(stable_baselines3, algo, None)
        if cls is None:
            raise CheckpointError(f"unknown SB3 algorithm {algo!r}; e.g. 'PPO', 'A2C', 'SAC'")
        try:
            self.model = cls.load(self.path, device=device)
        except Exception as exc:  # SB3 raises many kinds (even AssertionError) on a truncated or foreign zip
            raise CheckpointError(
                f"{self.path} is not a readable {algo} checkpoint ({type(exc).__name__}: {exc}); "
                "it may be truncated or from another library: retrain or restore it"
            ) from exc
        # torch comes with Stable-Baselines3 (the same optional dependency)
        from .portable_inference import PortableActor

        self._portable = PortableActor(self.model.policy)  # deterministic actions alike on every CPU
        for name, expected in (("observation", observation_space), ("action", action_space)):
            have = getattr(self.model, f"{name}_space")
            if expected is not None and not _same_space(have, expected):
                raise CheckpointError(f"{self.path} was trained with {name} space {have}, the agent has {expected}")

    def reset(self, seed: int | None = None) -> None:
        if seed is not None and not self.deterministic:
            self.model.set_random_seed(seed)

    def act(self, observation: Any) -> np.ndarray | int:
        if self.deterministic:
            return self._portable.act(observation)
        action, _ = self.model.predict(observation, deterministic=False)
        if np.ndim(action) == 0:
            return int(action)
        return np.asarray(action, np.float32)

    def __repr__(self) -> str:
        return f"SB3Policy({str(self.path)!r}, deterministic={self.deterministic})"


def _same_space(trained, agent) -> bool:
    """Same kind, size and shape; SB3 stores image spaces channel-first (C, H, W), so an
    agent's (H, W, C) image space matches its transposition."""
    if type(trained) is not type(agent) or getattr(trained, "n", None) != getattr(agent, "n", None):
        return False
    shape, expected = getattr(trained, "shape", None), getattr(agent, "shape", None)
    if shape == expected:
        return True
    return expected is not None and len(expected) == 3 and shape == (expected[2], expected[0], expected[1])

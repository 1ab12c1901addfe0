"""Target specs: which policy drives ``target_0``, named by a string.

A string names a target so that training and evaluation workers in other processes can
rebuild it:

* ``None`` or ``"setup"``: the setup's own scripted target (:mod:`pz_activetrack.envs.setups`);
* a name of :data:`SCRIPTED_TARGETS` (``"constant"``, ``"switching"``,
  ``"obstacle_course"``): a scripted target of :mod:`scripted_targets` with its
  defaults (the paper's), in whatever world the setup gives;
* ``"module:Class"``: any class following the policy protocol (``reset(seed)``,
  ``act(observation)``), constructed without arguments: bring your own;
* a path to a saved SB3 ``model.zip`` (or a folder holding one): a learned target, run
  with deterministic actions through :class:`pz_activetrack.policies.sb3.SB3Policy`; a
  ``config.json`` beside it may name the env settings it needs (``"target_env"``, e.g.
  its wheel-speed limit), which :func:`target_env_kwargs` returns;
* a torch export (a folder holding ``policy.pt`` + ``config.json``, or that
  ``policy.pt``, e.g. the target of ``python -m train.rllib``): run with deterministic
  actions through :class:`pz_activetrack.policies.torch_policy.TorchPolicy`, with the
  ``"target_env"`` of its ``config.json`` as for a saved model;
* ``"mix:A,B,..."``: one of the targets A, B, ... per episode, drawn uniformly from the
  episode's seed (used to harden trackers against an adversary and the scripted setups).
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from scripted_targets import ConstantWheels, ObstacleCourse, Policy, SwitchingWheels, Wander

from ..exceptions import ConfigError
from .export_files import TORCH_EXPORT_FILE, is_torch_export
from .sb3 import SB3Policy

# The scripted targets by name, built with their defaults (the paper's: setup 2 switches
# speeds every 200 steps). The setups of pz_activetrack.envs.setups refer to these names.
SCRIPTED_TARGETS: dict[str, Callable[[], Policy]] = {
    "constant": ConstantWheels,
    "switching": SwitchingWheels,
    "obstacle_course": ObstacleCourse,
    "wander": Wander,  # keeps 0.3-1 m from its anchor: the tracker for a target, the target for a distractor
}


def make_target(spec: str | None):
    """The policy for ``spec`` (see module docstring), or None for the setup's own."""
    if spec is None or spec == "setup":
        return None
    if spec.startswith("mix:"):
        return MixedTarget([make_target(part) for part in _mix_parts(spec)])
    if spec in SCRIPTED_TARGETS:
        return SCRIPTED_TARGETS[spec]()
    path = Path(spec)
    if is_torch_export(path):
        # torch is an optional dependency (the "train" extra), as Stable-Baselines3 is for SB3Policy
        from .torch_policy import TorchPolicy

        return TorchPolicy(path)
    if path.is_dir():
        path = path / "model.zip"
    if path.suffix == ".zip" or path.exists():
        return SB3Policy(path, device="cpu")
    if ":" in spec:
        module, _, name = spec.partition(":")
        try:
            cls = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"target {spec!r}: cannot import {name} from {module} ({exc})") from exc
        policy = cls()
        if not (callable(getattr(policy, "reset", None)) and callable(getattr(policy, "act", None))):
            raise ConfigError(f"target {spec!r} has no reset(seed) and act(observation) methods")
        return policy
    raise ConfigError(
        f"unknown target {spec!r}: use 'setup', one of {sorted(SCRIPTED_TARGETS)}, 'module:Class', or a path to a "
        "saved model.zip (or its folder)"
    )


class MixedTarget:
    """One of several target policies per episode, chosen uniformly from the reset seed."""

    def __init__(self, policies: list) -> None:
        if not policies or any(p is None for p in policies):
            raise ConfigError("a mix needs at least one target, and 'setup' cannot be part of it")
        self.policies = policies
        self.current = policies[0]
        self._rng = np.random.default_rng()

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.current = self.policies[int(self._rng.integers(len(self.policies)))]
        self.current.reset(None if seed is None else int(self._rng.integers(2**31)))

    def act(self, observation):
        return self.current.act(observation)

    def __repr__(self) -> str:
        return f"MixedTarget({self.policies!r})"


def _mix_parts(spec: str) -> list[str]:
    parts = [p.strip() for p in spec[len("mix:"):].split(",") if p.strip()]
    if not parts:
        raise ConfigError(f"target {spec!r}: a mix names its targets, e.g. 'mix:runs/adv/model.zip,constant'")
    return parts


def target_env_kwargs(spec: str | None) -> dict:
    """Env settings a target needs (``"target_env"`` in a saved model's config.json), merged over a mix."""
    if spec is None or spec == "setup" or spec in SCRIPTED_TARGETS:
        return {}
    if spec.startswith("mix:"):
        merged: dict = {}
        for part in _mix_parts(spec):
            merged.update(target_env_kwargs(part))
        return merged
    path = Path(spec)
    config = (path if path.is_dir() else path.parent) / "config.json"
    if path.exists() and config.is_file():
        try:
            return dict(json.loads(config.read_text()).get("target_env", {}))
        except (json.JSONDecodeError, AttributeError) as exc:
            raise ConfigError(f"{config} is not a readable config ({exc})") from exc
    return {}


def target_label(spec: str | None) -> str:
    """A short name for tables: 'setup', the scripted name, the class or the model's folder."""
    if spec is None or spec == "setup" or spec in SCRIPTED_TARGETS:
        return spec or "setup"
    if spec.startswith("mix:"):
        return "mix(" + ",".join(target_label(p) for p in _mix_parts(spec)) + ")"
    if ":" in spec and not Path(spec).exists():
        return spec.partition(":")[2]
    path = Path(spec)
    return path.parent.name if path.name in ("model.zip", TORCH_EXPORT_FILE) else path.name

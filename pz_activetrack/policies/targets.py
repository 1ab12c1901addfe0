"""Target specs: which policy drives ``target_0``, named by a string.

A string names a target so that training and evaluation workers in other processes can
rebuild it:

* ``None`` or ``"setup"``: the setup's own scripted target (:mod:`pz_activetrack.envs.setups`);
* a name of :data:`SCRIPTED_TARGETS` (``"constant"``, ``"switching"``,
  ``"obstacle_course"``, ``"obstacle_hugger"``): a scripted target of
  :mod:`scripted_targets` with its defaults (the paper's), in whatever world the setup
  gives;
* ``"module:Class"``: any class following the policy protocol (``reset(seed)``,
  ``act(observation)``), constructed without arguments: bring your own. A class
  attribute ``TARGET_ENV`` (a dict of env settings, e.g. the observation it needs) is
  applied to the env, as a saved target's ``"target_env"`` is;
* a folder whose ``config.json`` names a ``"policy"`` (``module:Class``) and its
  ``"params"`` (keyword arguments): a parametrised policy, e.g. an
  :class:`scripted_targets.ObstacleHugger` tuned by :mod:`experiments.escape_search`;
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

from scripted_targets import ConstantWheels, ObstacleCourse, ObstacleHugger, Policy, SwitchingWheels, Wander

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
    "obstacle_hugger": ObstacleHugger,  # evasive: needs its TARGET_ENV (the scan, the speed limit)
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
    if _parametrised(path):
        return _make_parametrised(path)
    if is_torch_export(path):
        # torch is an optional dependency (the "train" extra), as Stable-Baselines3 is for SB3Policy
        from .torch_policy import TorchPolicy

        return TorchPolicy(path)
    if path.is_dir():
        path = path / "model.zip"
    if path.suffix == ".zip" or path.exists():
        return SB3Policy(path, device="cpu")
    if ":" in spec:
        policy = _import_class(spec)()
        if not (callable(getattr(policy, "reset", None)) and callable(getattr(policy, "act", None))):
            raise ConfigError(f"target {spec!r} has no reset(seed) and act(observation) methods")
        return policy
    raise ConfigError(
        f"unknown target {spec!r}: use 'setup', one of {sorted(SCRIPTED_TARGETS)}, 'module:Class', or a path to a "
        "saved model.zip (or its folder)"
    )


def _import_class(spec: str) -> type:
    module, _, name = spec.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as exc:
        raise ConfigError(f"target {spec!r}: cannot import {name} from {module} ({exc})") from exc


def _read_config(path: Path) -> dict:
    try:
        config = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path} is not a readable config ({exc})") from exc
    if not isinstance(config, dict):
        raise ConfigError(f"{path} is not a readable config (a JSON object expected)")
    return config


def _parametrised(path: Path) -> bool:
    """Whether ``path`` is a folder of a parametrised policy (config.json with "policy", no model)."""
    config = path / "config.json"
    return path.is_dir() and config.is_file() and not (path / "model.zip").exists() \
        and "policy" in _read_config(config)


def _make_parametrised(path: Path):
    config = _read_config(path / "config.json")
    policy_spec, params = config["policy"], config.get("params", {})
    if not isinstance(policy_spec, str) or ":" not in policy_spec or not isinstance(params, dict):
        raise ConfigError(f"{path / 'config.json'}: 'policy' must be 'module:Class' and 'params' an object")
    try:
        policy = _import_class(policy_spec)(**params)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{path / 'config.json'}: {policy_spec} rejects its params ({exc})") from exc
    if not (callable(getattr(policy, "reset", None)) and callable(getattr(policy, "act", None))):
        raise ConfigError(f"{path / 'config.json'}: {policy_spec} has no reset(seed) and act(observation) methods")
    return policy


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
    if spec is None or spec == "setup":
        return {}
    if spec in SCRIPTED_TARGETS:
        return dict(getattr(SCRIPTED_TARGETS[spec], "TARGET_ENV", {}))
    if spec.startswith("mix:"):
        merged: dict = {}
        for part in _mix_parts(spec):
            merged.update(target_env_kwargs(part))
        return merged
    path = Path(spec)
    config = (path if path.is_dir() else path.parent) / "config.json"
    if path.exists() and config.is_file():
        target_env = _read_config(config).get("target_env", {})
        if not isinstance(target_env, dict):
            raise ConfigError(f"{config}: 'target_env' must be an object of env settings")
        return dict(target_env)
    if ":" in spec and not path.exists():
        return dict(getattr(_import_class(spec), "TARGET_ENV", {}))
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

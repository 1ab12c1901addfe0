"""Target specs for evaluation: which policy drives ``target_0``.

A target is named by a string (so that evaluation workers can rebuild it):

* ``None`` or ``"setup"``: the setup's own scripted target (:mod:`pz_activetrack.setups`);
* ``"constant"``, ``"switching"`` or ``"obstacle_course"``: a scripted target of
  :mod:`scripted_targets` by name, in whatever world the setup gives;
* ``"module:Class"``: any class following the policy protocol (``reset(seed)``,
  ``act(observation)``), constructed without arguments: bring your own;
* a path to a saved SB3 ``model.zip`` (or a folder holding one): a learned target, run
  with deterministic actions through :class:`pz_activetrack.policies.SB3Policy`; a
  ``config.json`` beside it may name the env settings it needs (``"target_env"``, e.g.
  its wheel-speed limit), which :func:`target_env_kwargs` returns;
* ``"mix:A,B,..."``: one of the targets A, B, ... per episode, drawn uniformly from the
  episode's seed (used to harden trackers against an adversary and the scripted setups).
"""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import numpy as np

SCRIPTED = {
    "constant": ("scripted_targets", "ConstantWheels", {}),
    "switching": ("scripted_targets", "SwitchingWheels", {"period": 200}),  # [paper] 200 steps
    "obstacle_course": ("scripted_targets", "ObstacleCourse", {"period": 200}),
}


def make_target(spec: str | None):
    """The policy for ``spec`` (see module docstring), or None for the setup's own."""
    if spec is None or spec == "setup":
        return None
    if spec.startswith("mix:"):
        return MixedTarget([make_target(part) for part in _mix_parts(spec)])
    if spec in SCRIPTED:
        module, name, kwargs = SCRIPTED[spec]
        return getattr(importlib.import_module(module), name)(**kwargs)
    path = Path(spec)
    if path.is_dir():
        path = path / "model.zip"
    if path.suffix == ".zip" or path.exists():
        from pz_activetrack.policies import SB3Policy

        return SB3Policy(path, device="cpu")
    if ":" in spec:
        module, _, name = spec.partition(":")
        try:
            cls = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as exc:
            raise ValueError(f"target {spec!r}: cannot import {name} from {module} ({exc})") from exc
        policy = cls()
        if not (callable(getattr(policy, "reset", None)) and callable(getattr(policy, "act", None))):
            raise ValueError(f"target {spec!r} has no reset(seed) and act(observation) methods")
        return policy
    raise ValueError(
        f"unknown target {spec!r}: use 'setup', one of {sorted(SCRIPTED)}, 'module:Class', or a path to a "
        "saved model.zip (or its folder)"
    )


class MixedTarget:
    """One of several target policies per episode, chosen uniformly from the reset seed."""

    def __init__(self, policies: list) -> None:
        if not policies or any(p is None for p in policies):
            raise ValueError("a mix needs at least one target, and 'setup' cannot be part of it")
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
        raise ValueError(f"target {spec!r}: a mix names its targets, e.g. 'mix:runs/adv/model.zip,constant'")
    return parts


def target_env_kwargs(spec: str | None) -> dict:
    """Env settings a target needs (``"target_env"`` in a saved model's config.json), merged over a mix."""
    if spec is None or spec == "setup" or spec in SCRIPTED:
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
            raise ValueError(f"{config} is not a readable config ({exc})") from exc
    return {}


def target_label(spec: str | None) -> str:
    """A short name for tables: 'setup', the scripted name, the class or the model's folder."""
    if spec is None or spec == "setup" or spec in SCRIPTED:
        return spec or "setup"
    if spec.startswith("mix:"):
        return "mix(" + ",".join(target_label(p) for p in _mix_parts(spec)) + ")"
    if ":" in spec and not Path(spec).exists():
        return spec.partition(":")[2]
    path = Path(spec)
    return path.parent.name if path.name == "model.zip" else path.name

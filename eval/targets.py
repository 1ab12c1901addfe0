"""Target specs for evaluation: which policy drives ``target_0``.

A target is named by a string (so that evaluation workers can rebuild it):

* ``None`` or ``"setup"``: the setup's own scripted target (:mod:`pz_activetrack.setups`);
* ``"constant"``, ``"switching"`` or ``"obstacle_course"``: a scripted target of
  :mod:`scripted_targets` by name, in whatever world the setup gives;
* ``"module:Class"``: any class following the policy protocol (``reset(seed)``,
  ``act(observation)``), constructed without arguments: bring your own;
* a path to a saved SB3 ``model.zip`` (or a folder holding one): a learned target, run
  with deterministic actions through :class:`pz_activetrack.policies.SB3Policy`.
"""

from __future__ import annotations

import importlib
from pathlib import Path

SCRIPTED = {
    "constant": ("scripted_targets", "ConstantWheels", {}),
    "switching": ("scripted_targets", "SwitchingWheels", {"period": 200}),  # [paper] 200 steps
    "obstacle_course": ("scripted_targets", "ObstacleCourse", {"period": 200}),
}


def make_target(spec: str | None):
    """The policy for ``spec`` (see module docstring), or None for the setup's own."""
    if spec is None or spec == "setup":
        return None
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


def target_label(spec: str | None) -> str:
    """A short name for tables: 'setup', the scripted name, the class or the model's folder."""
    if spec is None or spec == "setup" or spec in SCRIPTED:
        return spec or "setup"
    if ":" in spec and not Path(spec).exists():
        return spec.partition(":")[2]
    path = Path(spec)
    return path.parent.name if path.name == "model.zip" else path.name

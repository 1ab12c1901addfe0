"""What the env's agents do: the action spaces (wheel speeds, discrete or continuous) and
the decoding of an action dict into wheel speeds, checked (see :mod:`pz_activetrack.envs.env`,
"Action spaces")."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from ..config import EnvConfig
from ..exceptions import InvalidActionError

BOX_TOLERANCE = 1e-6  # float32 rounding of a value at +-1 is not "out of range"


def tracker_action_space(config: EnvConfig) -> spaces.Space:
    """A tracker's: ``Discrete((2k+1)**2)`` or ``Box(-1, 1, (2,))``."""
    return (
        spaces.Discrete(config.wheel_speed_levels**2)
        if config.action_type == "discrete"
        else spaces.Box(-1.0, 1.0, (2,), np.float32)
    )


def target_action_space(config: EnvConfig) -> spaces.Box:
    """A target's: ``Box(-f, f, (2,))``, ``f = target_max_wheel_fraction``."""
    target_limit = float(config.target_max_wheel_fraction)
    return spaces.Box(-target_limit, target_limit, (2,), np.float32)


def decode_actions(config: EnvConfig, action_spaces: dict[str, spaces.Space], agents: list[str],
                   actions: Any) -> dict[str, tuple[float, float]]:
    """Validate an action dict for the active ``agents`` and turn it into wheel speeds in rad/s."""
    if not isinstance(actions, dict):
        raise InvalidActionError(
            f"actions must be a dict {{agent: action}} for agents {agents}, "
            f"got {type(actions).__name__}"
        )
    unknown = sorted(set(actions) - set(agents), key=str)
    missing = [a for a in agents if a not in actions]
    if unknown:
        raise InvalidActionError(
            f"actions for unknown or inactive agent(s) {unknown}; active agents are {agents}"
        )
    if missing:
        raise InvalidActionError(
            f"missing action(s) for agent(s) {missing}; every active agent {agents} "
            "must act each step (drive a scripted agent with pz_activetrack.envs.wrappers)"
        )
    limit = config.epuck.max_wheel_speed_rad_s
    speeds = {}
    for agent in agents:
        space = action_spaces[agent]
        if isinstance(space, spaces.Discrete):
            left, right = discrete_levels(config, agent, space, actions[agent])
        else:
            left, right = box_fractions(config, agent, space, actions[agent])
        speeds[agent] = (left * limit, right * limit)
    return speeds


def discrete_levels(config: EnvConfig, agent: str, space: spaces.Discrete, action: Any) -> tuple[float, float]:
    """A discrete action (checked) as the (left, right) wheel speeds, fractions of the limit."""
    n = space.n
    if isinstance(action, (int, np.integer)) and not isinstance(action, bool):
        index = int(action)  # the common case, without NumPy calls
    else:
        value = np.asarray(action)
        if value.size != 1 or value.dtype.kind not in "iu":
            raise InvalidActionError(
                f"action for {agent} must be one integer in [0, {n}) (Discrete({n})), got {action!r}"
            )
        index = int(value.reshape(()))
    if not 0 <= index < n:
        raise InvalidActionError(f"action for {agent} is {index}, outside Discrete({n}) = [0, {n - 1}]")
    levels, k = config.wheel_speed_levels, config.discrete_k
    return index // levels / k - 1.0, index % levels / k - 1.0


def box_fractions(config: EnvConfig, agent: str, space: spaces.Box, action: Any) -> tuple[float, float]:
    """A continuous action (checked, or clipped with ``clip_actions``) as the (left, right) wheel
    speeds, fractions of the limit."""
    high = float(space.high[0])
    if isinstance(action, np.ndarray) and action.shape == (2,) and action.dtype.kind == "f":
        # the common case, checked without small-array NumPy calls (same numbers)
        left, right = action.tolist()
        if (math.isfinite(left) and math.isfinite(right)
                and (config.clip_actions or max(abs(left), abs(right)) <= high + BOX_TOLERANCE)):
            return min(max(left, -high), high), min(max(right, -high), high)
    try:
        value = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidActionError(f"action for {agent} must be 2 numbers, got {action!r}") from exc
    if value.shape != (2,):
        raise InvalidActionError(
            f"action for {agent} must have shape (2,) (left, right wheel), got shape {value.shape}"
        )
    if not np.isfinite(value).all():
        raise InvalidActionError(f"action for {agent} contains NaN or inf: {value.tolist()}")
    if np.abs(value).max() > high + BOX_TOLERANCE and not config.clip_actions:
        raise InvalidActionError(
            f"action for {agent} = {value.tolist()} is outside Box({-high:g}, {high:g}): actions are wheel "
            f"speeds as a fraction of the 6.28 rad/s limit; clip them with np.clip(a, {-high:g}, {high:g}) "
            "or create the env with clip_actions=True"
        )
    left, right = value.tolist()
    return min(max(left, -high), high), min(max(right, -high), high)

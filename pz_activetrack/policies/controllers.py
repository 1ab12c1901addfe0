"""A privileged tracking controller: a reference, not a learner.

:class:`PrivilegedTracker` reads the true relative geometry that the environment puts in
``infos["tracker_0"]`` (``distance_m``, ``bearing_rad``): information a camera-only
tracker does not have. It drives both tracking errors to zero with two PI loops,

    v     = kp_d (d - s) + ki_d * integral(d - s)        (m/s)
    omega = kp_a * bearing + ki_a * integral(bearing)    (rad/s)

turned into wheel speeds by inverse differential-drive kinematics and scaled down
together when a wheel would exceed the motor limit (turning keeps priority, so the
target stays in view). It is the demo's tracker and the upper-reference baseline: if it
cannot keep a target for 1000 steps, the task is not solvable under the speed limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import EnvConfig


@dataclass
class PIDGains:
    kp_distance: float = 3.0  # (m/s) per m
    ki_distance: float = 1.5  # (m/s) per m s
    kp_angle: float = 4.0  # (rad/s) per rad
    ki_angle: float = 2.0  # (rad/s) per rad s
    integral_limit: float = 0.5  # anti-windup bound on each integral (m s, rad s)


class PrivilegedTracker:
    """PI controller on the true distance and bearing (see module docstring)."""

    def __init__(self, config: EnvConfig | None = None, gains: PIDGains | None = None):
        self.config = config if config is not None else EnvConfig()
        self.gains = gains if gains is not None else PIDGains()
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self._integral = np.zeros(2)

    def wheel_fractions(self, distance_m: float, bearing_rad: float) -> tuple[float, float]:
        """Wheel speeds as fractions of the limit for one step."""
        cfg, g = self.config, self.gains
        dt = cfg.world.control_period_s
        error = np.array([distance_m - cfg.safe_distance_m, bearing_rad])
        self._integral = np.clip(self._integral + error * dt, -g.integral_limit, g.integral_limit)
        v = g.kp_distance * error[0] + g.ki_distance * self._integral[0]
        omega = g.kp_angle * error[1] + g.ki_angle * self._integral[1]
        spec = cfg.epuck
        limit = spec.max_wheel_speed_rad_s
        turn = omega * spec.axle_length_m / 2 / spec.wheel_radius_m  # rad/s per wheel
        turn = float(np.clip(turn, -limit, limit))
        forward = float(np.clip(v / spec.wheel_radius_m, -(limit - abs(turn)), limit - abs(turn)))
        return (forward - turn) / limit, (forward + turn) / limit

    def act(self, info: dict) -> np.ndarray | int:
        """Action for ``tracker_0`` from its info dict (continuous or nearest discrete)."""
        return wheel_fractions_to_action(self.config, *self.wheel_fractions(info["distance_m"], info["bearing_rad"]))


def wheel_fractions_to_action(config: EnvConfig, left: float, right: float) -> np.ndarray | int:
    """The tracker action for wheel speeds given as fractions of the limit: the Box
    action itself, or the discrete action of the nearest speed levels."""
    if config.action_type == "continuous":
        return np.array([left, right], np.float32)
    levels = np.rint((np.array([left, right]) + 1.0) * config.discrete_k).astype(int)
    return int(levels[0] * config.wheel_speed_levels + levels[1])

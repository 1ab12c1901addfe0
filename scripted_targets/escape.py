"""An evasive target: it hugs the obstacles so that they come between it and the tracker.

The lost rule ends an episode on the first frame with fewer than 8 target pixels, and
the crowded levels' obstacles are taller than the tracker's camera: a target that slips
around an obstacle while the tracker follows ~0.2 m behind is hidden for a frame or more,
however good the tracker. :class:`ObstacleHugger` does that with the 16-ray scan of
:class:`pz_activetrack.config.TargetObservationConfig` (so it needs an env made with
:data:`TARGET_ENV`), under the scripted targets' speed limit (0.6 of the wheel limit):

1. **Front clear?** Anything along the three forward rays nearer than ``front_m``: turn in
   place, away from the hugging side (never pushing into an obstacle or a robot).
2. **Hug.** An obstacle (not a robot) on the hugging side (``side`` +1: left, -1: right)
   within ``side_reach_m``: steer to hold it at ``hug_m`` from the body's rim, a
   proportional turn of ``hug_gain`` per metre of error. Along a box or a cylinder this
   circles it, and the tracker, cutting the corner behind, loses its line of sight.
3. **Seek.** Otherwise an obstacle within the scan's range: head for the one that scores
   best on nearness and on lying away from the tracker (``away_weight``), offset by
   ``seek_offset_rad`` so as to arrive beside it, with the obstacle on the hugging side.
4. **Flee.** Nothing in range: turn away from the tracker.

Every turn command is clipped to the speed limit and the two wheels scaled together, so
the target never drives faster than the scripted ones. The parameters are what
:mod:`experiments.escape_search` tunes against a frozen tracker (``PARAM_BOUNDS``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from . import observation as layout

SCAN_RAYS = 16
SCAN_RANGE_M = 1.0
MAX_WHEEL_FRACTION = 0.6  # the scripted targets' limit (docs/adversarial.md, "The rules")
N_IR_SENSORS = 8  # the default EpuckSpec's IR ring
# The env settings the policy needs (given to the env by pz_activetrack.policies.targets):
# the speed limit and the scan; the tracker's view is not used.
TARGET_ENV = {
    "target_max_wheel_fraction": MAX_WHEEL_FRACTION,
    "target_observation": {"scan_rays": SCAN_RAYS, "scan_range_m": SCAN_RANGE_M, "tracker_view": False},
}


@dataclass(frozen=True)
class HuggerParams:
    """The controller's parameters (see the module docstring); defaults set by hand."""

    side: float = 1.0  # > 0: keep obstacles on the left, <= 0: on the right
    speed: float = 0.6  # forward wheel command, fraction of the wheel limit
    hug_m: float = 0.05  # distance to hold from the hugged obstacle (m, from the rim)
    hug_gain: float = 8.0  # turn command per metre of hugging error
    heading_gain: float = 1.5  # turn command per radian of heading error (seek and flee)
    seek_offset_rad: float = 0.8  # aim this far beside the sought obstacle
    front_m: float = 0.07  # turn in place when anything is this near ahead (m)
    side_reach_m: float = 0.3  # an obstacle nearer than this on the hugging side is hugged (m)
    away_weight: float = 1.0  # preference for obstacles away from the tracker (vs. near ones)


# The search space of experiments.escape_search: (low, high) per parameter.
PARAM_BOUNDS: dict[str, tuple[float, float]] = {
    "side": (-1.0, 1.0), "speed": (0.3, MAX_WHEEL_FRACTION), "hug_m": (0.02, 0.15), "hug_gain": (2.0, 20.0),
    "heading_gain": (0.5, 4.0), "seek_offset_rad": (0.0, 1.5), "front_m": (0.03, 0.12),
    "side_reach_m": (0.1, 0.5), "away_weight": (0.0, 3.0),
}
assert set(PARAM_BOUNDS) == {f.name for f in fields(HuggerParams)}


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class ObstacleHugger:
    """Hug obstacles so that they hide the target from the tracker (module docstring)."""

    TARGET_ENV = TARGET_ENV

    def __init__(self, **params: float) -> None:
        self.configure(**params)
        angles = 2.0 * math.pi * np.arange(SCAN_RAYS) / SCAN_RAYS
        self._ray_angles = np.where(angles > math.pi, angles - 2.0 * math.pi, angles)  # in (-pi, pi]
        self._scan = layout.scan_slice(N_IR_SENSORS, SCAN_RAYS)

    def configure(self, **params: float) -> None:
        """Set the parameters (the others keep their defaults)."""
        unknown = sorted(set(params) - set(PARAM_BOUNDS))
        if unknown:
            raise ValueError(f"unknown ObstacleHugger parameters {unknown}; known: {sorted(PARAM_BOUNDS)}")
        self.params = HuggerParams(**{k: float(v) for k, v in params.items()})

    def reset(self, seed: int | None = None) -> None:
        """Nothing is drawn: the policy is deterministic."""

    def act(self, observation) -> np.ndarray:
        p = self.params
        obs = np.asarray(observation, np.float32)
        if obs.shape[0] < self._scan.stop:
            raise ValueError(f"ObstacleHugger needs the {SCAN_RAYS}-ray scan in the target's observation "
                             f"(an env made with {TARGET_ENV}); got an observation of {obs.shape[0]} values")
        scan = obs[self._scan].reshape(SCAN_RAYS, 2)
        proximity, robot = scan[:, 0], scan[:, 1]
        distance = np.where(proximity > 0, (1.0 - proximity) * SCAN_RANGE_M, np.inf)
        tracker_x, tracker_y = obs[layout.TRACKER_XY]
        tracker_bearing = math.atan2(tracker_y, tracker_x)
        side = 1.0 if p.side > 0 else -1.0
        if min(distance[0], distance[1], distance[-1]) < p.front_m:
            return self._wheels(0.0, -side * MAX_WHEEL_FRACTION)
        obstacle = (proximity > 0) & (robot < 0.5)
        on_side = obstacle & (side * self._ray_angles > 0.2) & (side * self._ray_angles < 2.4)
        side_distance = float(distance[on_side].min()) if on_side.any() else math.inf
        if side_distance < p.side_reach_m:
            turn = side * p.hug_gain * (side_distance - p.hug_m)
        elif obstacle.any():
            score = -distance + 0.3 * p.away_weight * np.cos(self._ray_angles - tracker_bearing - math.pi)
            best = int(np.argmax(np.where(obstacle, score, -np.inf)))
            turn = p.heading_gain * _wrap(self._ray_angles[best] - side * p.seek_offset_rad)
        else:
            turn = p.heading_gain * _wrap(tracker_bearing + math.pi)
        return self._wheels(p.speed, turn)

    @staticmethod
    def _wheels(forward: float, turn: float) -> np.ndarray:
        """(left, right) = forward -/+ turn, the turn clipped and both scaled into the limit."""
        turn = float(np.clip(turn, -MAX_WHEEL_FRACTION, MAX_WHEEL_FRACTION))
        left, right = forward - turn, forward + turn
        scale = min(1.0, MAX_WHEEL_FRACTION / max(abs(left), abs(right), 1e-9))
        return np.array([left * scale, right * scale], np.float32)

    def __repr__(self) -> str:
        return f"ObstacleHugger({asdict(self.params)})"

"""Random wheel-speed targets: the paper's setup 1 and setup 2 (Sec. III).

Trackability: the target is an e-puck like the tracker, so a target driving at the
tracker's top speed can never be caught up with, and a tracker that must also turn needs
spare speed. Wheel speeds are drawn uniformly from ``speed_range`` (fractions of the
6.28 rad/s limit), by default [0.2, 0.6]: the target always drives forwards at 0.026 to
0.077 m/s (20-60 % of the tracker's 0.129 m/s), along circles of radius >= 0.052 m
(never straight except by chance), turning at most 0.99 rad/s. The privileged
controller of :mod:`pz_activetrack.policies.controllers` keeps such targets in view for whole
episodes (see tests).
"""

from __future__ import annotations

import numpy as np

DEFAULT_SPEED_RANGE = (0.2, 0.6)  # fractions of the max wheel speed (ours, see above)


def _check_range(speed_range: tuple[float, float]) -> tuple[float, float]:
    low, high = (float(v) for v in speed_range)
    if not (-1.0 <= low <= high <= 1.0):
        raise ValueError(f"speed_range must satisfy -1 <= low <= high <= 1, got {speed_range!r}")
    return low, high


class ConstantWheels:
    """Setup 1: two wheel speeds drawn at each reset and kept for the whole episode."""

    def __init__(self, speed_range: tuple[float, float] = DEFAULT_SPEED_RANGE, seed: int | None = None):
        self.speed_range = _check_range(speed_range)
        self._rng = np.random.default_rng(seed)
        self.wheels = np.zeros(2, np.float32)
        self.steps = 0

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.steps = 0
        self._draw()

    def _draw(self) -> None:
        self.wheels = self._rng.uniform(*self.speed_range, size=2).astype(np.float32)

    def act(self, observation=None) -> np.ndarray:
        self.steps += 1
        return self.wheels.copy()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(speed_range={self.speed_range})"


class SwitchingWheels(ConstantWheels):
    """Setup 2: as :class:`ConstantWheels`, but new speeds every ``period`` steps
    (200 in the paper), i.e. at steps 200, 400, 600 and 800 of a 1000-step episode."""

    def __init__(self, period: int = 200, speed_range: tuple[float, float] = DEFAULT_SPEED_RANGE,
                 seed: int | None = None):
        if not isinstance(period, int) or period < 1:
            raise ValueError(f"period must be an int >= 1, got {period!r}")
        super().__init__(speed_range, seed)
        self.period = period  # [paper] 200 steps

    def act(self, observation=None) -> np.ndarray:
        if self.steps > 0 and self.steps % self.period == 0:
            self._draw()
        return super().act(observation)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(period={self.period}, speed_range={self.speed_range})"

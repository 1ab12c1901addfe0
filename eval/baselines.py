"""Baseline trackers the paper does not have, for the same tables.

* :class:`RandomTracker`: uniform random actions from the tracker's action space.
* :class:`PrivilegedBaseline`: :class:`pz_activetrack.controllers.PrivilegedTracker`,
  which reads the true distance and bearing from the env's info (an upper reference).
* :class:`PassiveTracker`: the classical decoupled pipeline the paper argues against.
  It finds the target in the tracker's own image by colour segmentation (the red
  target is the only saturated red thing), estimates the bearing from the blob's
  centroid column and the distance from its apparent width (pinhole camera, a cylinder
  of the e-puck's radius), and steers with the privileged controller's PI law on those
  *estimates*. When no target pixel is seen it turns towards the side it was last seen.

Trackers follow the policy protocol (``reset(seed)``, ``act(observation)``); those with
``uses_info = True`` are called as ``act(observation, info)`` by the evaluation.
"""

from __future__ import annotations

import math

import numpy as np

from pz_activetrack.config import EnvConfig
from pz_activetrack.controllers import PrivilegedTracker, wheel_fractions_to_action


class RandomTracker:
    uses_info = False

    def __init__(self, action_space) -> None:
        self.action_space = action_space

    def reset(self, seed: int | None = None) -> None:
        self.action_space.seed(seed)

    def act(self, observation):
        return self.action_space.sample()


class PrivilegedBaseline:
    uses_info = True

    def __init__(self, config: EnvConfig) -> None:
        self.controller = PrivilegedTracker(config)

    def reset(self, seed: int | None = None) -> None:
        self.controller.reset(seed)

    def act(self, observation, info):
        return self.controller.act(info)


def red_mask(image: np.ndarray) -> np.ndarray:
    """Pixels of the target's saturated red (uint8 RGB image)."""
    r, g, b = (image[..., i].astype(np.int16) for i in range(3))
    return (r > 90) & (r > 2 * g) & (r > 2 * b)


class PassiveTracker:
    """Colour segmentation + pinhole geometry + PI control (see module docstring)."""

    uses_info = False
    min_pixels = 3  # fewer red pixels than this: target not seen

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        self.controller = PrivilegedTracker(config)
        cam = config.camera
        self.focal_px = (cam.width_px / 2) / math.tan(cam.fov_x_rad / 2)
        self._last_side = 1.0

    def reset(self, seed: int | None = None) -> None:
        self.controller.reset(seed)
        self._last_side = 1.0

    def estimate(self, image: np.ndarray) -> tuple[float, float] | None:
        """(centre distance m, bearing rad) of the target from one image, or None."""
        mask = red_mask(image)
        if mask.sum() < self.min_pixels:
            return None
        columns = np.nonzero(mask.any(axis=0))[0]
        centre_px = (columns.max() + columns.min() + 1) / 2.0 - image.shape[1] / 2.0
        bearing = -math.atan(centre_px / self.focal_px)  # image x grows to the right, bearing + = left
        left = math.atan((columns.min() - image.shape[1] / 2.0) / self.focal_px)
        right = math.atan((columns.max() + 1 - image.shape[1] / 2.0) / self.focal_px)
        half_angle = max((right - left) / 2.0, 1e-3)
        radius = self.config.epuck.body_radius_m
        camera_to_centre = radius / math.sin(min(half_angle, math.pi / 2 - 1e-3))
        if columns.min() == 0 or columns.max() == image.shape[1] - 1:
            camera_to_centre = max(camera_to_centre, self.config.safe_distance_m)  # cut off at the edge
        return camera_to_centre + self.config.epuck.camera_position_m[0], bearing

    def act(self, observation):
        estimate = self.estimate(observation)
        if estimate is None:  # search: turn in place towards where it was last seen
            turn = 0.5 * self._last_side
            left, right = -turn, turn
        else:
            distance, bearing = estimate
            self._last_side = 1.0 if bearing >= 0 else -1.0
            left, right = self.controller.wheel_fractions(distance, bearing)
        return wheel_fractions_to_action(self.config, left, right)

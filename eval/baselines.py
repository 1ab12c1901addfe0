"""Baseline trackers the paper does not have, for the same tables.

* :class:`RandomTracker`: uniform random actions from the tracker's action space.
* :class:`PrivilegedBaseline`: :class:`pz_activetrack.policies.controllers.PrivilegedTracker`,
  which reads the true distance and bearing from the env's info (an upper reference).
* :class:`PassiveTracker`: the classical decoupled pipeline the paper argues against.
  It finds the target in the tracker's own image by colour segmentation (the red
  target is the only saturated red thing), estimates the bearing and distance from the
  blob's columns (:func:`target_from_columns`), and steers with the privileged
  controller's PI law on those *estimates*. When no target pixel is seen it turns
  towards the side it was last seen.
* :class:`VisualTracker`: the same decoupled pipeline as the vision community runs it,
  for targets colour cannot find (e.g. a look-alike e-puck): a single-object tracker of
  OpenCV contrib (CSRT or KCF), initialised once from the ground-truth box of the first
  frame, whose box columns give the estimates. When it reports a failure it searches
  like :class:`PassiveTracker`; it is never re-initialised.

Trackers follow the policy protocol (``reset(seed)``, ``act(observation)``); those with
``uses_info = True`` are called as ``act(observation, info)`` by the evaluation, and those
with ``uses_first_frame_box = True`` get ``start(observation, bbox)`` right after each
reset, with the ground-truth box ``(x, y, w, h)`` of the target in that first image, or
None when it is not visible (:meth:`pz_activetrack.envs.env.ActiveTrackingEnv.target_bbox_px`).
"""

from __future__ import annotations

import math

import numpy as np

from pz_activetrack.config import EnvConfig
from pz_activetrack.policies.controllers import PrivilegedTracker, wheel_fractions_to_action

SEARCH_TURN = 0.5  # wheel fraction of the in-place turn while the target is not seen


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


def target_from_columns(config: EnvConfig, left_px: float, right_px: float,
                        radius_m: float | None = None) -> tuple[float, float]:
    """(centre distance m, bearing rad) of an e-puck seen from image column ``left_px`` up
    to ``right_px`` (exclusive, pixel edges), by the pinhole model: the bearing of the
    span's centre, and the distance at which a cylinder of ``radius_m`` (default: the
    e-puck's body radius) subtends the span's angle. A span cut off by an image edge is
    only a lower bound on the apparent size, so its distance is not taken below the safe
    distance."""
    cam = config.camera
    focal_px = (cam.width_px / 2) / math.tan(cam.fov_x_rad / 2)
    half_width = cam.width_px / 2.0
    centre_px = (left_px + right_px) / 2.0 - half_width
    bearing = -math.atan(centre_px / focal_px)  # image x grows to the right, bearing + = left
    left = math.atan((left_px - half_width) / focal_px)
    right = math.atan((right_px - half_width) / focal_px)
    half_angle = max((right - left) / 2.0, 1e-3)
    radius = config.epuck.body_radius_m if radius_m is None else radius_m
    camera_to_centre = radius / math.sin(min(half_angle, math.pi / 2 - 1e-3))
    if left_px <= 0 or right_px >= cam.width_px:
        camera_to_centre = max(camera_to_centre, config.safe_distance_m)
    return camera_to_centre + config.epuck.camera_position_m[0], bearing


class _PIWithSearch:
    """The PI law on estimated (distance, bearing), or an in-place turn towards the side
    the target was seen last when there is no estimate: the steering both visual
    baselines share."""

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        self.controller = PrivilegedTracker(config)
        self._last_side = 1.0

    def reset(self, seed: int | None = None) -> None:
        self.controller.reset(seed)
        self._last_side = 1.0

    def steer(self, estimate: tuple[float, float] | None):
        if estimate is None:
            turn = SEARCH_TURN * self._last_side
            left, right = -turn, turn
        else:
            distance, bearing = estimate
            self._last_side = 1.0 if bearing >= 0 else -1.0
            left, right = self.controller.wheel_fractions(distance, bearing)
        return wheel_fractions_to_action(self.config, left, right)


class PassiveTracker(_PIWithSearch):
    """Colour segmentation + pinhole geometry + PI control (see module docstring)."""

    uses_info = False
    min_pixels = 3  # fewer red pixels than this: target not seen

    def estimate(self, image: np.ndarray) -> tuple[float, float] | None:
        """(centre distance m, bearing rad) of the target from one image, or None."""
        mask = red_mask(image)
        if mask.sum() < self.min_pixels:
            return None
        columns = np.nonzero(mask.any(axis=0))[0]
        return target_from_columns(self.config, float(columns.min()), float(columns.max() + 1))

    def act(self, observation):
        return self.steer(self.estimate(observation))


OPENCV_PACKAGE = "opencv-contrib-python-headless"
VISUAL_ALGORITHMS = ("csrt", "kcf")
# image enlargement before tracking, per algorithm, chosen on validation episodes (docs/evaluation.md)
DEFAULT_UPSCALE = {"csrt": 2, "kcf": 4}


def visible_half_width_m(config: EnvConfig) -> float:
    """Half the width of a whole e-puck seen from behind: the body and the wheels drawn
    just outside it (:mod:`pz_activetrack.sim.epuck`). A box around all the robot's pixels,
    like the ground-truth box, spans that, not the body alone."""
    return config.epuck.body_radius_m + config.epuck.wheel_width_m


def _import_contrib_cv2():
    """OpenCV with the contrib trackers, or an ImportError that names the package.

    OpenCV is an optional dependency (only these baselines use it), hence imported here
    rather than at module top. The plain ``opencv-python`` wheel (which SAPIEN pulls in)
    provides ``cv2`` without the contrib trackers, so their presence is checked too."""
    try:
        import cv2
    except ImportError as exc:
        raise ImportError(f"the visual-tracker baselines need OpenCV with its contrib modules: "
                          f"pip install {OPENCV_PACKAGE}") from exc
    if not (hasattr(cv2, "TrackerCSRT") and hasattr(cv2, "TrackerKCF")):
        raise ImportError(f"OpenCV {cv2.__version__} at {cv2.__file__} lacks the contrib trackers (CSRT, KCF): "
                          f"pip install {OPENCV_PACKAGE} (it provides the same cv2 module as opencv-python, "
                          "so with both installed the one installed last wins)")
    return cv2


class VisualTracker(_PIWithSearch):
    """An OpenCV single-object tracker + pinhole geometry + PI control (see module docstring).

    ``upscale``: the image is enlarged this many times (bilinear) before tracking,
    because CSRT's and KCF's features (HOG cells of 4 px, colour names) leave little of
    a target a few pixels wide at 64 x 64; boxes are mapped back to image pixels.
    None: :data:`DEFAULT_UPSCALE` of the algorithm."""

    uses_info = False
    uses_first_frame_box = True

    def __init__(self, config: EnvConfig, algorithm: str = "csrt", upscale: int | None = None) -> None:
        if algorithm not in VISUAL_ALGORITHMS:
            raise ValueError(f"algorithm must be one of {VISUAL_ALGORITHMS}, got {algorithm!r}")
        super().__init__(config)
        self._cv2 = _import_contrib_cv2()
        self._create = {"csrt": self._cv2.TrackerCSRT.create, "kcf": self._cv2.TrackerKCF.create}[algorithm]
        self.algorithm = algorithm
        self.upscale = DEFAULT_UPSCALE[algorithm] if upscale is None else int(upscale)
        if self.upscale < 1:
            raise ValueError(f"upscale must be >= 1, got {upscale}")
        self.radius_m = visible_half_width_m(config)
        self._tracker = None
        self._first_box: tuple[float, float, float, float] | None = None

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._tracker = None
        self._first_box = None

    def start(self, observation: np.ndarray, bbox: tuple[int, int, int, int] | None) -> None:
        """Initialise on the episode's first image from the target's box (x, y, w, h) in
        pixels; with None (target not visible) the tracker only searches this episode."""
        self._tracker = None
        self._first_box = None
        if bbox is None:
            return
        self._tracker = self._create()
        self._tracker.init(self._frame(observation), tuple(int(round(v * self.upscale)) for v in bbox))
        self._first_box = tuple(float(v) for v in bbox)

    def track(self, observation: np.ndarray) -> tuple[float, float, float, float] | None:
        """The target's box (x, y, w, h) in image pixels, or None when the tracker failed
        (or was never started). The first image after :meth:`start` gives its own box."""
        if self._first_box is not None:
            box, self._first_box = self._first_box, None
            return box
        if self._tracker is None:
            return None
        ok, box = self._tracker.update(self._frame(observation))
        return tuple(v / self.upscale for v in box) if ok else None

    def estimate(self, observation: np.ndarray) -> tuple[float, float] | None:
        """(centre distance m, bearing rad) from the tracked box's columns within the image, or None."""
        box = self.track(observation)
        if box is None:
            return None
        left, right = max(box[0], 0.0), min(box[0] + box[2], float(self.config.camera.width_px))
        if right <= left:
            return None
        return target_from_columns(self.config, left, right, self.radius_m)

    def act(self, observation):
        return self.steer(self.estimate(observation))

    def _frame(self, observation: np.ndarray) -> np.ndarray:
        """The RGB observation as the BGR image OpenCV expects, enlarged by ``upscale``."""
        bgr = self._cv2.cvtColor(np.ascontiguousarray(observation), self._cv2.COLOR_RGB2BGR)
        if self.upscale == 1:
            return bgr
        return self._cv2.resize(bgr, None, fx=self.upscale, fy=self.upscale, interpolation=self._cv2.INTER_LINEAR)

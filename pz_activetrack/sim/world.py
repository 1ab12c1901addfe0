"""The world of one env as the env sees it: :class:`TrackingWorld`, the scene of
:mod:`pz_activetrack.sim.scene` (:class:`~pz_activetrack.sim.scene.ArenaScene`: built,
posed and stepped there) and what is read from it each step: every tracker's camera frame
with the targets' and distractors' pixel counts (:class:`View`), the relative geometry of a
tracker and a target (:class:`Geometry`, :meth:`TrackingWorld.evaluate`: what the task is
judged on), the IR proximity readings and scan rays of a robot, contacts, and the top-down
overview frame.

Coordinates: x, y on the floor, z up, metres; headings counter-clockwise from +x,
radians. The tracker's camera looks along the tracker's heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import sapien

from ..config import EnvConfig
from ..randomization.camera import camera_noise, degrade
from ..rendering import awake
from ..rendering.mask_shader import read_rgba
from ..rendering.renderer import follow_render_threads, set_camera_shader
from .scene import (
    DISTRACTOR_ALPHA_MIN,
    MASK_DISTRACTOR,
    MASK_LEVELS,
    OVERVIEW_HEIGHT_M,
    TARGET,
    TARGET_ALPHA_MIN,
    TRACKER,
    ArenaScene,
    mask_level,
    wrap_angle,
)


@dataclass(frozen=True)
class View:
    """What one tracker's camera saw in a step."""

    image: np.ndarray  # RGB uint8, height x width x 3
    target_pixels: tuple[int, ...]  # visible pixels of each target, by target index
    distractor_pixels: int
    mask: np.ndarray  # the mask (alpha or segmentation ids) the counts come from


IR_CLEARANCE_MARGIN_M = 0.01  # slack on the IR pre-check (bodies move < 5 mm per sub-step)


@dataclass(frozen=True)
class Geometry:
    """Relative geometry of the two robots at one instant (planar, SI units)."""

    distance_m: float  # centre-to-centre distance between the robots
    bearing_rad: float  # direction camera -> target centre, relative to the optical axis; + = left
    target_in_tracker: tuple[float, float]  # target centre in the tracker frame (x fwd, y left)
    tracker_in_target: tuple[float, float]  # tracker centre in the target frame
    relative_heading_rad: float  # tracker heading minus target heading, wrapped


class TrackingWorld(ArenaScene):
    """The SAPIEN scene of one environment instance (:class:`~pz_activetrack.sim.scene.ArenaScene`),
    with the frames, geometry and sensing the env reads from it."""

    def __init__(self, config: EnvConfig) -> None:
        super().__init__(config)
        self._overview = None
        self._views: dict[str, View] = {}  # each tracker's last frame

    # ------------------------------------------------------------------ sensing
    def request_view(self) -> None:
        """Start rendering every tracker's camera for the current poses. The renderer works
        while Python goes on; :meth:`read_view` / :meth:`read_views` wait for the frames.
        The env computes geometry, rewards, the targets' sensing and the sight lines in
        between, and this method draws the frames' pixel noise (randomised levels) before it
        returns, so that all of it runs while the renderer's thread draws."""
        follow_render_threads()
        awake.touch()
        self.scene.update_render()
        for camera in self.cameras.values():
            camera.take_picture()
        if self.appearance is not None:
            # the frames' pixel noise (None for an episode without), drawn while they render: the
            # same draws, in camera order, that reading them would make; a second request before
            # a read keeps the first's
            shape = (self.config.camera.height_px, self.config.camera.width_px, 3)
            for name in self.cameras:
                if name not in self._pending_noise:
                    self._pending_noise[name] = camera_noise(self.appearance, shape, self._noise_rng)

    def read_views(self) -> dict[str, View]:
        """Every tracker's frame requested last, with its target and distractor pixel counts."""
        self._views = {tracker: self._read(tracker, camera) for tracker, camera in self.cameras.items()}
        return self._views

    def read_view(self) -> tuple[np.ndarray, int]:
        """tracker_0's frame requested last: (RGB uint8 H x W x 3, visible pixels of target_0).
        With several trackers use :meth:`read_views`, which reads every camera."""
        view = self.read_views()[TRACKER]
        return view.image, view.target_pixels[0]

    def _read(self, tracker: str, camera) -> View:
        picture = read_rgba(camera, self._picture)
        noise = self._pending_noise.pop(tracker, None)
        n_targets = len(self._target_seg_ids)
        if self._target_mask:  # one readback: the masks are in the alpha channel
            alpha = picture[..., 3]
            if n_targets == 1:
                target = int(np.count_nonzero(alpha >= TARGET_ALPHA_MIN))
                distractors = (int(np.count_nonzero(alpha >= DISTRACTOR_ALPHA_MIN)) - target
                               if self._distractor_seg_ids.size else 0)
                return View(self._camera_image(picture, noise), (target,), distractors, alpha)
            levels = (alpha.astype(np.uint16) * MASK_LEVELS + 127) // 255
            counts = np.bincount(levels.ravel(), minlength=MASK_LEVELS + 1)
            return View(self._camera_image(picture, noise), tuple(int(counts[mask_level(j)]) for j in range(n_targets)),
                        int(counts[MASK_DISTRACTOR]), levels)
        image = self._camera_image(picture, noise)
        name, channel = self._segmentation
        seg = camera.get_picture(name)[..., channel]
        targets = tuple(int(np.count_nonzero(seg == i)) for i in self._target_seg_ids)
        distractors = (int(np.count_nonzero(np.isin(seg, self._distractor_seg_ids)))
                       if self._distractor_seg_ids.size else 0)
        return View(image, targets, distractors, seg)

    def _target_mask_of(self, tracker: str, target_index: int) -> np.ndarray | None:
        view = self._views.get(tracker)
        if view is None:
            return None
        if not self._target_mask:
            return view.mask == self._target_seg_ids[target_index]
        if len(self._target_seg_ids) == 1:
            return view.mask >= TARGET_ALPHA_MIN
        return view.mask == mask_level(target_index)

    def tracker_view(self) -> tuple[np.ndarray, int]:
        """Render the tracker camera now: (RGB uint8 image H x W x 3, visible target pixels)."""
        self.request_view()
        return self.read_view()

    def _camera_image(self, picture: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
        """RGB of the tracker's picture, through the randomised camera model if any (``noise``:
        its pixel noise drawn ahead by :meth:`request_view`, or None to draw it now)."""
        image = _rgb_uint8(picture)
        if self.appearance is not None and self.appearance.degrades:
            image = degrade(image, self.appearance, self._noise_rng, noise)
        return image

    @property
    def camera_shader(self) -> str:
        """The shader this scene's cameras were made with: a SAPIEN shader's name, or the
        folder of the target-mask shader derived from it (:mod:`pz_activetrack.rendering.mask_shader`)."""
        return self._shader

    @property
    def picture_name(self) -> str:
        """The picture a tracker camera's frame is read from: RGB and target mask in one
        (:func:`pz_activetrack.rendering.mask_shader.read_rgba` reads it as ``(H, W, 4)`` uint8)."""
        return self._picture

    @property
    def distractor_pixels(self) -> int:
        """Pixels of distractors in tracker_0's frame read last (0 without distractors)."""
        view = self._views.get(TRACKER)
        return view.distractor_pixels if view is not None else 0

    def target_bbox_px(self, tracker: str = TRACKER, target_index: int = 0) -> tuple[int, int, int, int] | None:
        """Ground-truth box ``(x, y, width, height)`` in pixels of a target's visible
        pixels in a tracker's frame read last (image x to the right, y down), or None when
        none is visible. Computed on demand from the mask, not every step."""
        mask = self._target_mask_of(tracker, target_index)
        if mask is None:
            return None
        ys, xs = np.nonzero(mask)
        if xs.size == 0:
            return None
        return int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)

    def evaluate(self, tracker: str = TRACKER, target: str = TARGET) -> Geometry:
        """Relative geometry of a tracker and a target, from the simulator's true poses."""
        tx, ty, tyaw = self.pose(tracker)
        gx, gy, gyaw = self.pose(target)
        cx, cy = self.camera_xy(tx, ty, tyaw)
        dx, dy = gx - tx, gy - ty
        c, s = math.cos(tyaw), math.sin(tyaw)
        cg, sg = math.cos(gyaw), math.sin(gyaw)
        return Geometry(
            distance_m=math.hypot(dx, dy),
            bearing_rad=wrap_angle(math.atan2(gy - cy, gx - cx) - tyaw),
            target_in_tracker=(c * dx + s * dy, -s * dx + c * dy),
            tracker_in_target=(-(cg * dx + sg * dy), -(-sg * dx + cg * dy)),
            relative_heading_rad=wrap_angle(tyaw - gyaw),
        )

    def ir_readings(self, name: str) -> np.ndarray:
        """The robot's 8 IR proximity readings in [0, 1]: 1 - distance / range to the
        nearest surface along each sensor ray (0 = nothing within ``ir_range_m``)."""
        spec = self.config.epuck
        x, y, yaw = self.pose(name)
        readings = np.zeros(len(spec.ir_sensor_angles_rad), np.float32)
        start = spec.body_radius_m + 1e-4
        if self._nothing_within(name, x, y, start + spec.ir_range_m + IR_CLEARANCE_MARGIN_M):
            return readings  # no collider in reach: every ray would miss (saves 8 raycasts)
        system = self.scene.physx_system
        for i, angle in enumerate(spec.ir_sensor_angles_rad):
            d = np.array([math.cos(yaw + angle), math.sin(yaw + angle), 0.0], np.float32)
            origin = np.array([x + start * d[0], y + start * d[1], spec.ir_height_m], np.float32)
            hit = system.raycast(origin, d, spec.ir_range_m)
            if hit is not None:
                readings[i] = max(0.0, 1.0 - hit.distance / spec.ir_range_m)
        return readings

    def scan(self, name: str, rays: int, range_m: float) -> np.ndarray:
        """A ring of ``rays`` rays from the robot's rim at the IR sensors' height, the first
        along its heading, then counter-clockwise: ``(proximity, robot)`` per ray, flattened,
        with ``proximity = 1 - distance / range_m`` to the first surface (0: none within
        ``range_m``) and ``robot`` 1 where that surface belongs to another robot
        (:class:`pz_activetrack.config.TargetObservationConfig`)."""
        spec = self.config.epuck
        x, y, yaw = self.pose(name)
        out = np.zeros(2 * rays, np.float32)
        start = spec.body_radius_m + 1e-4
        system = self.scene.physx_system
        for i in range(rays):
            angle = yaw + 2.0 * math.pi * i / rays
            d = np.array([math.cos(angle), math.sin(angle), 0.0], np.float32)
            origin = np.array([x + start * d[0], y + start * d[1], spec.ir_height_m], np.float32)
            hit = system.raycast(origin, d, range_m)
            if hit is not None:
                out[2 * i] = max(0.0, 1.0 - hit.distance / range_m)
                out[2 * i + 1] = float(hit.component.entity.name in self.robots)
        return out

    def _nothing_within(self, name: str, x: float, y: float, reach_m: float) -> bool:
        """True when no collider (wall, other robot, obstacle) can come within ``reach_m``
        of the point (x, y): a conservative test on bounding circles. Only a shortcut (the
        rays are cast whenever it says False), so rounding at its threshold changes no reading."""
        inner = self.config.world.arena_size_m / 2 - reach_m  # walls' inner faces at +-arena/2
        if abs(x) > inner or abs(y) > inner:
            return False
        radius = self.config.epuck.body_radius_m
        for other in self.robots:
            if other != name:
                ox, oy, _ = self.pose(other)
                if math.hypot(ox - x, oy - y) < reach_m + radius:
                    return False
        ox, oy, r = self._obstacle_circles  # one vector test: crowded levels have ~30 obstacles
        return bool(np.all(np.hypot(ox - x, oy - y) >= reach_m + r))

    def touching(self, name_a: str, name_b: str, tolerance_m: float = 1e-3) -> bool:
        """True when PhysX reports a contact closer than ``tolerance_m`` between an
        entity named ``name_a`` and one named ``name_b`` (e.g. "target_0", "obstacle")."""
        for contact in self.scene.get_contacts():
            if {body.entity.name for body in contact.bodies} == {name_a, name_b} and any(
                point.separation < tolerance_m for point in contact.points
            ):
                return True
        return False

    # ------------------------------------------------------------------ overview
    def render_overview(self, size_px: int) -> np.ndarray:
        """Top-down frame following the robots, with the tracker's view inset (uint8 RGB)."""
        if self._overview is None:
            set_camera_shader(self._shader)  # another scene may have chosen another one since
            self._overview = self.scene.add_camera("overview", size_px, size_px, 1.0, 0.05, 10.0)
        agents = [self.robots[name].pose2d() for name in (*self.tracker_names, *self.target_names)]
        cx, cy = sum(p[0] for p in agents) / len(agents), sum(p[1] for p in agents) / len(agents)
        # looking straight down; image up = world +x
        self._overview.entity.set_pose(
            sapien.Pose([cx, cy, OVERVIEW_HEIGHT_M], [math.sqrt(0.5), 0, math.sqrt(0.5), 0])
        )
        self.scene.update_render()
        self._overview.take_picture()
        frame = _rgb_uint8(read_rgba(self._overview, self._picture))
        self.camera.take_picture()
        view = _rgb_uint8(read_rgba(self.camera, self._picture))
        scale = max(1, size_px // (3 * view.shape[1]))
        inset = np.repeat(np.repeat(view, scale, axis=0), scale, axis=1)
        h, w = inset.shape[:2]
        frame[: h + 4, : w + 4] = 255
        frame[2 : h + 2, 2 : w + 2] = inset
        return frame

    def close(self) -> None:
        """Drop the scene (the shared renderer stays alive for the next one)."""
        self._views = {}
        self._overview = None
        super().close()


def _rgb_uint8(picture: np.ndarray) -> np.ndarray:
    """RGB uint8 from a colour picture (uint8 as set by :mod:`pz_activetrack.rendering.renderer` or read by
    :func:`pz_activetrack.rendering.mask_shader.read_rgba`, or float)."""
    if picture.dtype == np.uint8:
        if picture.ndim == 3 and picture.shape[2] == 4 and picture.flags.c_contiguous:
            # the same bytes as copying picture[..., :3], in ~1.5 us against ~20 us a 64 x 64 frame
            return cv2.cvtColor(picture, cv2.COLOR_RGBA2RGB)
        return np.ascontiguousarray(picture[..., :3])
    return (np.clip(picture[..., :3], 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)

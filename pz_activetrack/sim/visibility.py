"""How much of the target the tracker's camera can see: ``info["target_visible_fraction"]``.

The fraction of ``SIGHT_LINES`` sight lines from the camera to points spread evenly
across the target's visible width (its body circle's silhouette, at the camera's
height) that lie inside the camera's horizontal field of view and reach the target
unobstructed (a PhysX raycast: walls, obstacles, distractors and the tracker itself
block them). 1 is a target fully in view and unoccluded, 0 one that is hidden or out of
view; a target cut by the image edge or half behind an obstacle is in between. It is a
geometric measure, independent of the rendered pixels (``target_pixels``), and cheap:
without obstacles or distractors no ray is cast.
"""

from __future__ import annotations

import math

import numpy as np

from .scene import TARGET, TRACKER

SIGHT_LINES = 5
_SURFACE_EPS_M = 2e-3  # a hit this close before the sample point is the target's own surface


def target_visible_fraction(world, tracker: str = TRACKER, target: str = TARGET) -> float:
    """See the module docstring; ``world`` is a :class:`pz_activetrack.sim.world.TrackingWorld`."""
    cfg = world.config
    tx, ty, tyaw = world.pose(tracker)
    gx, gy, _ = world.pose(target)
    cx, cy = world.camera_xy(tx, ty, tyaw)
    dx, dy = gx - cx, gy - cy
    distance = math.hypot(dx, dy)
    radius = cfg.epuck.body_radius_m
    if distance <= radius:
        return 1.0
    centre = math.atan2(dy, dx)
    half_width = math.asin(radius / distance)
    half_fov = cfg.camera.fov_x_rad / 2
    occluders = bool(world.obstacles) or len(world.robots) > 2
    height = cfg.epuck.camera_position_m[2]
    visible = 0
    for k in range(SIGHT_LINES):
        angle = centre + half_width * (2 * k / (SIGHT_LINES - 1) - 1) * 0.98
        if abs(_wrap(angle - tyaw)) > half_fov:
            continue
        if not occluders:
            visible += 1
            continue
        direction = np.array([math.cos(angle), math.sin(angle), 0.0], np.float32)
        start = _exit_distance(cx - tx, cy - ty, direction, radius)  # leave the tracker's own body
        origin = np.array([cx + start * direction[0], cy + start * direction[1], height], np.float32)
        reach = distance + radius  # beyond the target's far side
        hit = world.scene.physx_system.raycast(origin, direction, reach)
        if hit is not None and hit.component.entity.name == target:
            visible += 1
    return visible / SIGHT_LINES


def _exit_distance(ox: float, oy: float, direction: np.ndarray, radius: float) -> float:
    """Distance along ``direction`` from a point (ox, oy) inside a circle of ``radius``
    around the origin to the circle, plus a small margin."""
    ux, uy = float(direction[0]), float(direction[1])
    b = ox * ux + oy * uy
    c = ox * ox + oy * oy - radius * radius
    return -b + math.sqrt(max(b * b - c, 0.0)) + _SURFACE_EPS_M


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi

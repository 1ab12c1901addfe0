"""Seeded random obstacle layouts (see :class:`pz_activetrack.config.ObstacleField`)."""

from __future__ import annotations

import math

import numpy as np

from ..config import ObstacleField, ObstacleSpec

MAX_TRIES_PER_OBSTACLE = 200


def footprint_radius_m(shape: str, size_m: tuple[float, float, float]) -> float:
    """Radius (m) of the bounding circle of a footprint of ``shape`` and ``size_m``."""
    sx, sy, _ = size_m
    return sx / 2 if shape == "cylinder" else math.hypot(sx, sy) / 2


def bounding_radius_m(spec: ObstacleSpec) -> float:
    """Radius (m) of the obstacle's footprint's bounding circle."""
    return footprint_radius_m(spec.shape, spec.size_m)


def sample_layout(field: ObstacleField, rng: np.random.Generator,
                  keep_clear_xy: list[tuple[float, float]]) -> tuple[ObstacleSpec, ...]:
    """Draw ``field.count`` obstacles (fewer only if the region is too crowded to place
    more after many tries), none within ``start_clearance_m`` of the points in
    ``keep_clear_xy`` and at least ``min_gap_m`` apart from each other."""
    placed: list[ObstacleSpec] = []
    circles: list[tuple[float, float, float]] = []  # (x m, y m, bounding radius m) of each placed
    for _ in range(field.count):
        shape = "cylinder" if rng.random() < field.cylinder_fraction else "box"
        height = rng.uniform(*field.height_m)
        if shape == "cylinder":
            d = rng.uniform(*field.cylinder_diameter_m)
            size = (d, d, height)
        else:
            size = (rng.uniform(*field.box_side_m), rng.uniform(*field.box_side_m), height)
        yaw = rng.uniform(-math.pi, math.pi)
        r = footprint_radius_m(shape, size)
        for _ in range(MAX_TRIES_PER_OBSTACLE):
            radius = field.region_radius_m * math.sqrt(rng.random())
            angle = rng.uniform(-math.pi, math.pi)
            x, y = radius * math.cos(angle), radius * math.sin(angle)
            if _fits(x, y, r, circles, keep_clear_xy, field):  # a spec only for the one that fits
                placed.append(ObstacleSpec(shape, (x, y), size, yaw))
                circles.append((x, y, r))
                break
    return tuple(placed)


def _fits(x: float, y: float, r: float, circles: list[tuple[float, float, float]], keep_clear_xy,
          field: ObstacleField) -> bool:
    """True when a footprint of bounding radius ``r`` (m) at (x, y) keeps its clearances to
    the start points and to the placed obstacles' bounding ``circles``."""
    for px, py in keep_clear_xy:
        if math.hypot(x - px, y - py) < field.start_clearance_m + r:
            return False
    for ox, oy, other in circles:
        if math.hypot(x - ox, y - oy) < r + other + field.min_gap_m:
            return False
    return True

"""Seeded random obstacle layouts (see :class:`pz_activetrack.config.ObstacleField`)."""

from __future__ import annotations

import math

import numpy as np

from .config import ObstacleField, ObstacleSpec

MAX_TRIES_PER_OBSTACLE = 200


def bounding_radius_m(spec: ObstacleSpec) -> float:
    """Radius of the obstacle's footprint's bounding circle."""
    sx, sy, _ = spec.size_m
    return sx / 2 if spec.shape == "cylinder" else math.hypot(sx, sy) / 2


def sample_layout(field: ObstacleField, rng: np.random.Generator,
                  keep_clear_xy: list[tuple[float, float]]) -> tuple[ObstacleSpec, ...]:
    """Draw ``field.count`` obstacles (fewer only if the region is too crowded to place
    more after many tries), none within ``start_clearance_m`` of the points in
    ``keep_clear_xy`` and at least ``min_gap_m`` apart from each other."""
    placed: list[ObstacleSpec] = []
    for _ in range(field.count):
        shape = "cylinder" if rng.random() < field.cylinder_fraction else "box"
        height = rng.uniform(*field.height_m)
        if shape == "cylinder":
            d = rng.uniform(*field.cylinder_diameter_m)
            size = (d, d, height)
        else:
            size = (rng.uniform(*field.box_side_m), rng.uniform(*field.box_side_m), height)
        yaw = rng.uniform(-math.pi, math.pi)
        for _ in range(MAX_TRIES_PER_OBSTACLE):
            radius = field.region_radius_m * math.sqrt(rng.random())
            angle = rng.uniform(-math.pi, math.pi)
            candidate = ObstacleSpec(shape, (radius * math.cos(angle), radius * math.sin(angle)), size, yaw)
            if _fits(candidate, placed, keep_clear_xy, field):
                placed.append(candidate)
                break
    return tuple(placed)


def _fits(candidate: ObstacleSpec, placed: list[ObstacleSpec], keep_clear_xy, field: ObstacleField) -> bool:
    x, y = candidate.position_m
    r = bounding_radius_m(candidate)
    for px, py in keep_clear_xy:
        if math.hypot(x - px, y - py) < field.start_clearance_m + r:
            return False
    for other in placed:
        ox, oy = other.position_m
        if math.hypot(x - ox, y - oy) < r + bounding_radius_m(other) + field.min_gap_m:
            return False
    return True

"""Triangle meshes of the static obstacles, all in one, for a single draw.

A level with many obstacles spends most of each camera frame on per-shape overhead in
the renderer (one draw per shape on lavapipe). :func:`obstacles_mesh` builds the boxes
and upright cylinders of a layout as one mesh (flat-shaded box faces, smooth cylinder
sides, ``CYLINDER_SEGMENTS`` facets) in world coordinates, which the world draws as one
shape while each obstacle keeps its own collision shape
(``WorldConfig.merge_obstacle_visuals``).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..config import ObstacleSpec

CYLINDER_SEGMENTS = 16

# a unit cube's faces: (normal, four corners counter-clockwise seen from outside)
_CUBE_FACES = (
    ((1, 0, 0), ((1, -1, -1), (1, 1, -1), (1, 1, 1), (1, -1, 1))),
    ((-1, 0, 0), ((-1, 1, -1), (-1, -1, -1), (-1, -1, 1), (-1, 1, 1))),
    ((0, 1, 0), ((1, 1, -1), (-1, 1, -1), (-1, 1, 1), (1, 1, 1))),
    ((0, -1, 0), ((-1, -1, -1), (1, -1, -1), (1, -1, 1), (-1, -1, 1))),
    ((0, 0, 1), ((-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1))),
    ((0, 0, -1), ((-1, 1, -1), (1, 1, -1), (1, -1, -1), (-1, -1, -1))),
)


@functools.cache
def _unit_box() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cube of corners (+-1, +-1, +-1): (vertices, normals, triangles), four vertices
    per face so that each face is flat-shaded."""
    vertices, normals, triangles = [], [], []
    for normal, corners in _CUBE_FACES:
        start = len(vertices)
        vertices += corners
        normals += [normal] * 4
        triangles += [(start, start + 1, start + 2), (start, start + 2, start + 3)]
    return _frozen(np.array(vertices, float)), _frozen(np.array(normals, float)), _frozen(np.array(triangles))


@functools.cache
def _unit_cylinder() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An upright cylinder's ring of unit directions, its normals and triangles: side
    vertices (bottom ring, top ring), top cap ring, top centre (the bottom is never seen)."""
    angles = np.linspace(0.0, 2 * math.pi, CYLINDER_SEGMENTS, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    n = CYLINDER_SEGMENTS
    normals = np.concatenate([ring, ring, np.tile([0, 0, 1.0], (n, 1)), [[0, 0, 1.0]]])
    triangles = []
    for i in range(n):
        j = (i + 1) % n
        triangles += [(i, j, n + j), (i, n + j, n + i)]  # side quad
        triangles.append((2 * n + i, 2 * n + j, 3 * n))  # top cap
    return _frozen(ring), _frozen(normals), _frozen(np.array(triangles))


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)  # shared by every layout's mesh
    return array


def _box(spec: ObstacleSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    vertices, normals, triangles = _unit_box()
    return vertices * (np.array(spec.size_m) / 2), normals, triangles


def _cylinder(spec: ObstacleSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    radius, height = spec.size_m[0] / 2, spec.size_m[2]
    ring, normals, triangles = _unit_cylinder()
    bottom, top = ring * radius + [0, 0, -height / 2], ring * radius + [0, 0, height / 2]
    return np.concatenate([bottom, top, top, [[0, 0, height / 2]]]), normals, triangles


def obstacles_mesh(obstacles: tuple[ObstacleSpec, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, triangles, normals, uvs) of all ``obstacles`` in world coordinates
    (float32 / uint32 arrays, as SAPIEN's ``RenderShapeTriangleMesh`` takes them)."""
    all_vertices, all_normals, all_triangles, offset = [], [], [], 0
    for spec in obstacles:
        vertices, normals, triangles = _box(spec) if spec.shape == "box" else _cylinder(spec)
        c, s = math.cos(spec.yaw_rad), math.sin(spec.yaw_rad)
        rotation = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        centre = np.array([spec.position_m[0], spec.position_m[1], spec.size_m[2] / 2])
        all_vertices.append(vertices @ rotation.T + centre)
        all_normals.append(normals @ rotation.T)
        all_triangles.append(triangles + offset)
        offset += len(vertices)
    vertices = np.concatenate(all_vertices).astype(np.float32)
    return (vertices, np.concatenate(all_triangles).astype(np.uint32), np.concatenate(all_normals).astype(np.float32),
            np.zeros((len(vertices), 2), np.float32))

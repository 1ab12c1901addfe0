"""The environment's global state, for centralised critics (MAPPO, QMIX-style mixers):
``env.state()`` and ``env.state_space``.

A fixed-size float32 vector: ``ROBOT_STATE_SIZE`` numbers per robot, robots in the
order tracker(s), target(s), distractors (``TrackingWorld.robots``), then the episode's
progress. Per robot, at offset ``ROBOT_STATE_SIZE * i``:

| offset | entry | unit / range |
|--------|-------|--------------|
| 0-1 | x, y of the robot's centre in the world frame (arena centre = 0) | m, [-arena/2, arena/2] |
| 2-3 | cos, sin of its heading | [-1, 1] |
| 4-5 | its wheel speeds (left, right), last command | fraction of the limit, [-1, 1] |

and the last entry is ``step / max_cycles`` in [0, 1]. Velocities follow from the wheel
speeds (differential drive, :mod:`pz_activetrack.sim.epuck`).
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

ROBOT_STATE_SIZE = 6
POSITION, HEADING, WHEELS = slice(0, 2), slice(2, 4), slice(4, 6)


def robot_count(config) -> int:
    return config.n_trackers + config.n_targets + config.world.distractors


def state_space(config) -> spaces.Box:
    n = robot_count(config)
    half = config.world.arena_size_m / 2
    per_robot_low = np.array([-half, -half, -1, -1, -1, -1], np.float32)
    low = np.concatenate([np.tile(per_robot_low, n), [0.0]]).astype(np.float32)
    return spaces.Box(low, -low + np.concatenate([np.zeros(n * ROBOT_STATE_SIZE), [1.0]]).astype(np.float32),
                      dtype=np.float32)


def global_state(world, step: int, config) -> np.ndarray:
    """The state vector of the module docstring for ``world`` at ``step``."""
    state = np.empty(robot_count(config) * ROBOT_STATE_SIZE + 1, np.float32)
    limit = config.epuck.max_wheel_speed_rad_s
    half = config.world.arena_size_m / 2
    for i, (name, robot) in enumerate(world.robots.items()):
        x, y, yaw = world.pose(name)
        left, right = robot.wheel_speeds_rad_s
        base = ROBOT_STATE_SIZE * i
        state[base:base + ROBOT_STATE_SIZE] = (min(max(x, -half), half), min(max(y, -half), half), math.cos(yaw),
                                               math.sin(yaw), left / limit, right / limit)
    state[-1] = step / config.max_cycles
    return state

"""What the env's agents observe and what its infos hold: the observation spaces (the
tracker's camera image, the target's vector), the target's observation and a distractor's
(the layout of :mod:`scripted_targets.observation`), and the schema of every info dict
(:data:`INFO_FIELDS`); see :mod:`pz_activetrack.envs.env`, "Observation spaces"."""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from scripted_targets import observation as target_obs_layout

from ..config import EnvConfig
from ..sim.scene import TARGET
from ..sim.world import TrackingWorld


def image_space(config: EnvConfig) -> spaces.Box:
    """The tracker's observation space in the configured image format."""
    height, width = config.camera.height_px, config.camera.width_px
    shape = (height, width, 3) if config.image_layout == "hwc" else (3, height, width)
    if config.image_dtype == "float32":
        return spaces.Box(0.0, 1.0, shape, np.float32)
    return spaces.Box(0, 255, shape, np.uint8)


# The keys and Python types of every info dict the env returns (ActiveTrackingEnv._info):
# a fixed schema, so that vector envs can lay out their shared buffers before any reset
# (pz_activetrack.vector.vector_env).
INFO_FIELDS: dict[str, type] = {
    "reward_distance": float, "reward_angle": float, "distance_m": float, "bearing_rad": float,
    "distance_error": float, "angle_error": float, "target_pixels": int, "target_visible_fraction": float,
    "distractor_pixels": int, "lost_steps": int, "step": int, "success": bool,
}


def target_observation_space(config: EnvConfig) -> spaces.Box:
    layout = target_obs_layout
    extra = config.target_observation
    size = layout.target_observation_size(len(config.epuck.ir_sensor_angles_rad), extra.scan_rays,
                                          extra.tracker_view)
    low, high = np.zeros(size, np.float32), np.ones(size, np.float32)
    reach = 1.5 * config.world.arena_size_m  # beyond any distance inside the arena
    low[layout.WHEELS] = -1.0
    low[layout.TRACKER_XY], high[layout.TRACKER_XY] = -reach, reach
    low[layout.RELATIVE_HEADING] = -1.0
    return spaces.Box(low, high, dtype=np.float32)


def target_observation(config: EnvConfig, world: TrackingWorld, space: spaces.Box, target: str, geometry,
                       step: int) -> np.ndarray:
    """A target's observation (``space``: its observation space) at ``step``, the tracker-view part
    zero (filled from the frame once read: ``ActiveTrackingEnv._add_tracker_view``)."""
    obs = np.empty(space.shape, np.float32)
    limit = config.epuck.max_wheel_speed_rad_s
    left, right = world.robots[target].wheel_speeds_rad_s
    layout = target_obs_layout
    obs[layout.WHEELS] = (left / limit, right / limit)
    high = space.high[layout.TRACKER_XY]
    obs[layout.TRACKER_XY] = np.clip(geometry.tracker_in_target, -high, high)
    obs[layout.RELATIVE_HEADING] = (np.cos(geometry.relative_heading_rad), np.sin(geometry.relative_heading_rad))
    obs[layout.PROGRESS] = step / config.max_cycles
    n_ir = len(config.epuck.ir_sensor_angles_rad)
    obs[layout.IR_START:layout.IR_START + n_ir] = world.ir_readings(target)
    extra = config.target_observation
    if extra.scan_rays:
        obs[layout.scan_slice(n_ir, extra.scan_rays)] = world.scan(target, extra.scan_rays, extra.scan_range_m)
    if extra.tracker_view:
        obs[layout.tracker_view_slice(n_ir, extra.scan_rays)] = 0.0  # filled from the frame (_add_tracker_view)
    return obs


def distractor_observation(config: EnvConfig, world: TrackingWorld, shape: tuple[int, ...], name: str,
                           step: int) -> np.ndarray:
    """A distractor's observation: the target's layout about itself, with the target
    as its anchor (:mod:`scripted_targets.observation`)."""
    layout = target_obs_layout
    obs = np.zeros(shape, np.float32)
    robot = world.robots[name]
    x, y, yaw = world.pose(name)
    ax, ay, ayaw = world.pose(TARGET)
    c, s = math.cos(yaw), math.sin(yaw)
    limit = config.epuck.max_wheel_speed_rad_s
    obs[layout.WHEELS] = (robot.wheel_speeds_rad_s[0] / limit, robot.wheel_speeds_rad_s[1] / limit)
    obs[layout.ANCHOR_XY] = (c * (ax - x) + s * (ay - y), -s * (ax - x) + c * (ay - y))
    obs[layout.ANCHOR_HEADING] = (math.cos(ayaw - yaw), math.sin(ayaw - yaw))
    obs[layout.PROGRESS] = step / config.max_cycles
    n_ir = len(config.epuck.ir_sensor_angles_rad)
    obs[layout.IR_START:layout.IR_START + n_ir] = world.ir_readings(name)
    return obs

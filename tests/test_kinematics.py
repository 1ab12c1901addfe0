"""Commanded wheel speeds give the differential-drive trajectory (real PhysX)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pz_activetrack.config import EnvConfig, ObstacleSpec, WorldConfig
from pz_activetrack.sim.epuck import body_velocity, ideal_pose_after
from pz_activetrack.sim.scene import TARGET, TRACKER
from pz_activetrack.sim.world import TrackingWorld

SECONDS = 10.0


@pytest.fixture()
def world():
    w = TrackingWorld(EnvConfig())
    w.reset(np.random.default_rng(0))
    # park the target far away so that it never interferes
    w.robots[TARGET].place(3.0, 3.0, 0.0)
    yield w
    w.close()


def drive(world, left, right, seconds=SECONDS, name=TRACKER):
    steps = round(seconds / world.config.world.control_period_s)
    heights, tilts = [], []
    for _ in range(steps):
        world.step({name: (left, right)})
        pose = world.robots[name].entity.get_pose()
        heights.append(pose.p[2])
        w, x, y, z = pose.q
        tilts.append(math.hypot(x, y))  # roll/pitch part of the quaternion
    return steps * world.config.world.control_period_s, np.array(heights), np.array(tilts)


def test_kinematics_formula():
    spec = EnvConfig().epuck
    v, omega = body_velocity(6.28, 6.28, spec)
    assert v == pytest.approx(6.28 * 0.0205) and omega == 0.0
    v, omega = body_velocity(3.0, 5.0, spec)
    assert v == pytest.approx(0.0205 * 4.0)
    assert omega == pytest.approx(0.0205 * 2.0 / 0.052)
    assert v / omega == pytest.approx(0.104)  # the ideal radius of the (3, 5) circle


def test_straight_run_distance_within_1_percent(world):
    world.robots[TRACKER].place(0.0, 0.0, 0.3)
    duration, heights, tilts = drive(world, 6.28, 6.28)
    x, y, yaw = world.robots[TRACKER].pose2d()
    ideal = 6.28 * 0.0205 * duration
    travelled = math.hypot(x, y)
    assert travelled == pytest.approx(ideal, rel=0.01)
    assert abs(travelled - ideal) < 1e-4  # in fact within 0.1 mm
    assert yaw == pytest.approx(0.3, abs=1e-6)  # no heading drift on a straight run
    assert np.ptp(heights) < 1e-6 and tilts.max() < 1e-6  # no tipping, no bouncing


def test_circle_radius_within_1_percent(world):
    world.robots[TRACKER].place(0.0, 0.0, 0.0)
    spec = world.config.epuck
    v, omega = body_velocity(3.0, 5.0, spec)
    ideal_radius = v / omega  # 0.104 m, centre at (0, R)
    radii = []
    steps = round(SECONDS / world.config.world.control_period_s)
    for _ in range(steps):
        world.step({TRACKER: (3.0, 5.0)})
        x, y, _ = world.robots[TRACKER].pose2d()
        radii.append(math.hypot(x, y - ideal_radius))
    radii = np.array(radii)
    assert np.abs(radii - ideal_radius).max() < 0.01 * ideal_radius
    end = ideal_pose_after((0.0, 0.0, 0.0), 3.0, 5.0, steps * world.config.world.control_period_s, spec)
    x, y, yaw = world.robots[TRACKER].pose2d()
    assert math.hypot(x - end[0], y - end[1]) < 0.01 * ideal_radius
    wrapped = (end[2] + math.pi) % (2 * math.pi) - math.pi
    assert yaw == pytest.approx(wrapped, abs=1e-3)  # 7.9 rad turned, as the kinematics say


def test_no_drift_at_zero_command(world):
    world.robots[TRACKER].place(0.5, -0.2, 1.0)
    start = world.robots[TRACKER].pose2d()  # float32 in PhysX
    assert start == pytest.approx((0.5, -0.2, 1.0), abs=1e-7)
    drive(world, 0.0, 0.0)
    assert world.robots[TRACKER].pose2d() == start  # not a bit of drift


def test_spin_in_place(world):
    world.robots[TRACKER].place(0.0, 0.0, 0.0)
    duration, _, _ = drive(world, -2.0, 2.0, seconds=1.0)
    x, y, yaw = world.robots[TRACKER].pose2d()
    assert math.hypot(x, y) < 1e-6
    _, omega = body_velocity(-2.0, 2.0, world.config.epuck)
    expected = (omega * duration + math.pi) % (2 * math.pi) - math.pi
    assert yaw == pytest.approx(expected, abs=1e-5)


def test_wheel_command_is_clipped_to_motor_limit(world):
    world.robots[TRACKER].command(100.0, -100.0)
    assert world.robots[TRACKER].wheel_speeds_rad_s == (6.28, -6.28)


def test_walls_stop_the_robot(closing):
    cfg = EnvConfig.from_kwargs(world=WorldConfig(arena_size_m=1.0, start_position_jitter_m=0.0))
    w = closing(TrackingWorld(cfg))
    w.reset(np.random.default_rng(0))
    w.robots[TARGET].place(0.0, 0.35, 0.0)
    w.robots[TRACKER].place(0.0, 0.0, 0.0)
    drive(w, 6.28, 6.28, seconds=10.0)  # 1.29 m at full speed towards the wall at x = 0.5
    x, y, _ = w.robots[TRACKER].pose2d()
    radius = cfg.epuck.body_radius_m
    assert x <= 0.5 - radius + 1e-3, f"tracker went into the wall: x = {x}"
    assert x > 0.5 - radius - 5e-3, f"tracker stopped before the wall: x = {x}"
    assert abs(y) < 0.01


def test_obstacle_stops_the_robot(closing):
    box = ObstacleSpec("box", (0.5, 0.0), (0.1, 0.4, 0.1))
    cfg = EnvConfig.from_kwargs(world={"obstacles": (box,)})
    w = closing(TrackingWorld(cfg))
    w.reset(np.random.default_rng(0))
    w.robots[TARGET].place(3.0, 3.0, 0.0)
    w.robots[TRACKER].place(0.0, 0.0, 0.0)
    drive(w, 6.28, 6.28, seconds=6.0)
    x, _, _ = w.robots[TRACKER].pose2d()
    assert x <= 0.45 - cfg.epuck.body_radius_m + 1e-3


def test_robots_collide_and_do_not_overlap(world):
    world.robots[TARGET].place(0.3, 0.0, 0.0)
    world.robots[TRACKER].place(0.0, 0.0, 0.0)
    min_gap = np.inf
    for _ in range(round(5.0 / world.config.world.control_period_s)):
        world.step({TRACKER: (6.28, 6.28), TARGET: (0.0, 0.0)})
        (tx, ty, _), (gx, gy, _) = world.robots[TRACKER].pose2d(), world.robots[TARGET].pose2d()
        min_gap = min(min_gap, math.hypot(gx - tx, gy - ty))
    assert min_gap > 2 * world.config.epuck.body_radius_m - 2e-3
    # the stationary target was pushed forwards by the tracker
    assert world.robots[TARGET].pose2d()[0] > 0.35

"""Scripted target policies in the real environment (setups 1, 2 and obstacles)."""

from __future__ import annotations

import numpy as np
import pytest

import pz_activetrack
from pz_activetrack.config import ObstacleField
from pz_activetrack.envs import setups
from scripted_targets import ConstantWheels, ObstacleCourse, Policy, SwitchingWheels
from scripted_targets import observation as layout

STOP = 12  # discrete tracker action: both wheels at 0 rad/s


def target_wheels_over_episode(env, steps: int, seed: int) -> np.ndarray:
    """The target's commanded wheel speeds, from its own observation, step by step."""
    obs, _ = env.reset(seed=seed)
    wheels = []
    for _ in range(steps):
        obs, *_ = env.step({"tracker_0": STOP})
        wheels.append(env._observation[layout.WHEELS].copy())
    return np.array(wheels)


@pytest.mark.fast
def test_policies_follow_the_protocol():
    for policy in (ConstantWheels(), SwitchingWheels(), ObstacleCourse()):
        assert isinstance(policy, Policy)


def test_constant_wheels_keep_their_speeds_for_1000_steps(closing):
    env = closing(setups.make_env("setup1", lost_min_pixels=0))
    wheels = target_wheels_over_episode(env, 1000, seed=3)
    assert (wheels == wheels[0]).all()
    low, high = ConstantWheels().speed_range
    assert (low <= wheels[0]).all() and (wheels[0] <= high).all()
    assert wheels[0][0] != wheels[0][1]  # a curved path
    other = target_wheels_over_episode(env, 1, seed=4)
    assert not np.array_equal(other[0], wheels[0])  # new speeds for a new episode


def test_switching_wheels_change_exactly_every_200_steps(closing):
    env = closing(setups.make_env("setup2", lost_min_pixels=0))
    wheels = target_wheels_over_episode(env, 1000, seed=5)
    changes = [t for t in range(1, 1000) if not np.array_equal(wheels[t], wheels[t - 1])]
    # wheels[t] is the command of step t + 1: new speeds from step 201, 401, 601, 801 on
    assert changes == [200, 400, 600, 800]


def test_same_seed_same_target_path_and_different_seed_different_path(closing):
    def path(seed):
        env = closing(setups.make_env("setup2", lost_min_pixels=0, max_cycles=300))
        env.reset(seed=seed)
        points = []
        while env.agents:
            env.step({"tracker_0": STOP})
            points.append(env.unwrapped._world.robots["target_0"].pose2d())
        env.close()
        return np.array(points)

    a, b, c = path(9), path(9), path(10)
    assert np.array_equal(a, b)
    assert np.abs(a - c).max() > 0.05


@pytest.mark.fast
def test_wheel_policies_are_deterministic_per_seed_and_cheap():
    import time

    for cls in (ConstantWheels, SwitchingWheels, ObstacleCourse):
        p, q = cls(), cls()
        p.reset(seed=1)
        q.reset(seed=1)
        obs = np.zeros(15, np.float32)
        start = time.perf_counter()
        for _ in range(1000):
            assert np.array_equal(p.act(obs), q.act(obs))
        assert (time.perf_counter() - start) / 2000 < 1e-4  # well under 0.1 ms per action


@pytest.mark.fast
def test_speed_range_is_validated():
    with pytest.raises(ValueError, match="speed_range"):
        ConstantWheels(speed_range=(0.5, 0.2))
    with pytest.raises(ValueError, match="period"):
        SwitchingWheels(period=0)


def _episodes_with_a_hit(policy, episodes: int) -> tuple[int, int]:
    # A denser field than the default and straighter paths, so that every episode
    # meets obstacles; the tracker stands still and the lost rule is off, so the
    # target roams the full 600 steps.
    env = pz_activetrack.parallel_env(
        lost_min_pixels=0, max_cycles=600,
        world={"obstacle_field": ObstacleField(count=60, region_radius_m=1.5)},
    )
    hits = 0
    for episode in range(episodes):
        obs, _ = env.reset(seed=episode)
        policy.reset(seed=1000 + episode)
        hit = False
        while env.agents:
            obs, *_ = env.step({"tracker_0": STOP, "target_0": policy.act(obs["target_0"])})
            hit = hit or env._world.touching("target_0", "obstacle")
        hits += hit
    env.close()
    return hits, episodes


def test_obstacle_course_avoids_obstacles_where_plain_switching_wheels_hit_them():
    hits, n = _episodes_with_a_hit(ObstacleCourse(speed_range=(0.45, 0.6)), 8)
    control_hits, _ = _episodes_with_a_hit(SwitchingWheels(speed_range=(0.45, 0.6)), 8)
    assert hits / n == 0.0, f"ObstacleCourse touched an obstacle in {hits} of {n} episodes"
    assert control_hits / n >= 0.5, "the field is too sparse for this test to mean anything"


@pytest.mark.fast
def test_obstacle_course_turns_away_from_the_nearer_side():
    policy = ObstacleCourse()
    policy.reset(seed=0)
    obs = np.zeros(15, np.float32)
    obs[layout.IR_START + 0] = 0.6  # ps0: obstacle front right
    left, right = policy.act(obs)
    assert left < 0 < right  # turn left, in place
    policy.reset(seed=0)
    obs[:] = 0
    obs[layout.IR_START + 7] = 0.6  # ps7: obstacle front left
    left, right = policy.act(obs)
    assert right < 0 < left


@pytest.mark.parametrize("setup", ["setup1", "setup2"])
def test_privileged_tracker_keeps_the_target_for_whole_episodes(setup, closing):
    """The task is solvable under the speed limits: the reference controller never
    loses a scripted target (2 seeded episodes of 1000 steps per setup)."""
    from pz_activetrack.policies.controllers import PrivilegedTracker

    env = closing(setups.make_parallel_env(setup))
    tracker, target = PrivilegedTracker(env.config), setups.target_policy(setup)
    for episode in range(2):
        obs, infos = env.reset(seed=100 + episode)
        tracker.reset()
        target.reset(seed=episode)
        steps, errors = 0, []
        while env.agents:
            obs, _, _, _, infos = env.step(
                {"tracker_0": tracker.act(infos["tracker_0"]), "target_0": target.act(obs["target_0"])}
            )
            steps += 1
            errors.append(infos["tracker_0"]["distance_error"])
        assert steps == 1000
        assert np.mean(errors) < 0.02


def test_ir_precheck_never_changes_the_readings(monkeypatch, closing):
    """The bounding-circle shortcut in ir_readings returns exactly what the 8 raycasts give."""
    import math

    from pz_activetrack.envs import setups
    from pz_activetrack.sim.world import TrackingWorld

    env = closing(setups.make_parallel_env("obstacles", world={"arena_size_m": 4.0}))
    rng = np.random.default_rng(5)
    compared = nonzero = 0
    for seed in range(3):
        env.reset(seed=seed)
        world = env.unwrapped._world
        for _ in range(150):
            x, y = rng.uniform(-1.95, 1.95, 2) if rng.random() < 0.2 else rng.uniform(-1.6, 1.6, 2)
            world.robots["target_0"].place(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
            quick = world.ir_readings("target_0")
            with monkeypatch.context() as m:
                m.setattr(TrackingWorld, "_nothing_within", lambda *a: False)
                full = world.ir_readings("target_0")
            assert np.array_equal(quick, full)
            compared += 1
            nonzero += bool(full.any())
    assert compared == 450 and nonzero >= 20  # the comparison includes many positions near something

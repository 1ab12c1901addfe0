"""Episode end: lost target (out of view, too far, occluded) and truncation."""

from __future__ import annotations

import numpy as np
import pytest

import pz_activetrack
from pz_activetrack.config import ObstacleSpec

STOP = np.zeros(2, np.float32)
TRACKER_STOP = 12  # discrete action with both wheels at level k = 2 (0 rad/s)


def run_until_end(env, target_action, limit=2000):
    steps, last = 0, None
    while env.agents and steps < limit:
        obs, rewards, terms, truncs, infos = env.step({"tracker_0": TRACKER_STOP, "target_0": target_action})
        steps += 1
        last = (terms, truncs, infos)
    return steps, last


def test_action_12_is_standing_still(closing):
    env = closing(pz_activetrack.parallel_env())
    env.reset(seed=0)
    before = env._world.robots["tracker_0"].pose2d()
    env.step({"tracker_0": TRACKER_STOP, "target_0": STOP})
    assert env._world.robots["tracker_0"].pose2d() == before


def test_target_leaving_the_view_ends_the_episode(closing):
    env = closing(pz_activetrack.parallel_env())
    env.reset(seed=0)
    world = env._world
    world.robots["tracker_0"].place(0.0, 0.0, 0.0)
    world.robots["target_0"].place(0.25, 0.0, np.pi / 2)  # in view, about to drive off sideways
    steps, (terms, truncs, infos) = run_until_end(env, np.ones(2, np.float32))
    info = infos["tracker_0"]
    assert terms == {"tracker_0": True, "target_0": True}
    assert truncs == {"tracker_0": False, "target_0": False}
    assert info["target_pixels"] < env.config.lost_min_pixels
    assert info["angle_error"] > 0.3  # it left through the side of the field of view
    assert env.agents == []
    # 0.129 m/s sideways from 0.22 m: the target crosses the 0.42 rad half-fov within ~1 s
    assert 10 < steps < 60


def test_target_driving_away_is_lost_by_distance(closing):
    env = closing(pz_activetrack.parallel_env())
    env.reset(seed=0)
    env._world.robots["tracker_0"].place(0.0, 0.0, 0.0)
    env._world.robots["target_0"].place(0.25, 0.0, 0.0)  # straight ahead, driving away
    steps, (terms, _, infos) = run_until_end(env, np.ones(2, np.float32))
    info = infos["tracker_0"]
    assert terms["tracker_0"]
    assert info["angle_error"] < 0.05  # still dead ahead: lost because it is too small
    assert 1.0 < info["distance_m"] < 2.0


def test_target_hidden_behind_an_obstacle_ends_the_episode(closing):
    wall = ObstacleSpec("box", (0.45, 0.15), (0.04, 0.2, 0.1))  # a screen between the paths
    env = closing(pz_activetrack.parallel_env(world={"obstacles": (wall,)}))
    env.reset(seed=0)
    env._world.robots["tracker_0"].place(0.0, 0.0, 0.0)
    env._world.robots["target_0"].place(0.6, -0.1, np.pi / 2)  # beyond the screen, driving behind it
    pixels = []
    while env.agents:
        _, _, terms, _, infos = env.step({"tracker_0": TRACKER_STOP, "target_0": np.full(2, 0.5, np.float32)})
        pixels.append(infos["tracker_0"]["target_pixels"])
    info = infos["tracker_0"]
    assert terms["tracker_0"]
    assert pixels[0] > 30  # fully visible at the start (~55 px at 0.6 m)
    # lost while well inside the field of view and close: occlusion, not distance or angle
    assert info["angle_error"] < 0.3 and info["distance_m"] < 0.7
    assert info["target_pixels"] < env.config.lost_min_pixels


def test_lost_patience_delays_termination(closing):
    env = closing(pz_activetrack.parallel_env(lost_patience_steps=5))
    env.reset(seed=0)
    env._world.robots["tracker_0"].place(0.0, 0.0, 0.0)
    env._world.robots["target_0"].place(0.25, 0.0, np.pi / 2)
    lost_counts = []
    while env.agents:
        _, _, terms, _, infos = env.step({"tracker_0": TRACKER_STOP, "target_0": np.ones(2, np.float32)})
        lost_counts.append(infos["tracker_0"]["lost_steps"])
    assert lost_counts[-5:] == [1, 2, 3, 4, 5]


@pytest.mark.parametrize("max_cycles", [1, 25])
def test_truncation_at_max_cycles(max_cycles, closing):
    env = closing(pz_activetrack.parallel_env(max_cycles=max_cycles))
    obs, infos = env.reset(seed=2)
    assert infos["tracker_0"]["success"] is False
    steps, successes = 0, []
    while env.agents:
        obs, rewards, terms, truncs, infos = env.step({"tracker_0": TRACKER_STOP, "target_0": STOP})
        steps += 1
        successes.append(infos["tracker_0"]["success"])
    assert steps == max_cycles
    assert truncs == {"tracker_0": True, "target_0": True}
    assert terms == {"tracker_0": False, "target_0": False}
    assert obs["target_0"][6] == pytest.approx(1.0)  # step / max_cycles
    # ManiSkill's success: the target kept to the last step, reported at that step only
    assert successes == [False] * (max_cycles - 1) + [True] and infos["target_0"]["success"] is True


def test_a_lost_target_is_no_success(closing):
    env = closing(pz_activetrack.parallel_env(max_cycles=1000))
    env.reset(seed=0)
    env._world.robots["tracker_0"].place(0.0, 0.0, 0.0)
    env._world.robots["target_0"].place(0.25, 0.0, np.pi / 2)  # about to drive off sideways
    _, (terms, _, infos) = run_until_end(env, np.ones(2, np.float32))
    assert terms["tracker_0"] and infos["tracker_0"]["success"] is False


def test_start_state_has_target_in_view_at_safe_distance(closing):
    env = closing(pz_activetrack.parallel_env())
    for seed in range(30):
        _, infos = env.reset(seed=seed)
        info = infos["tracker_0"]
        assert 0.18 - 1e-9 <= info["distance_m"] <= 0.22 + 1e-9
        assert info["angle_error"] <= 0.15 + 1e-9
        assert info["target_pixels"] > 300

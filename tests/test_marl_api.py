"""What MARL libraries need from the env: observation formats, the global state, a
render() that takes the mode again, and discrete actions checked as Gymnasium does."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo.utils import parallel_to_aec

import pz_activetrack
from pz_activetrack.envs import setups
from pz_activetrack.envs.state import HEADING, POSITION, ROBOT_STATE_SIZE, WHEELS
from pz_activetrack.exceptions import InvalidActionError


def test_image_formats_are_the_same_pixels(closing):
    base = closing(pz_activetrack.parallel_env())
    chw = closing(pz_activetrack.parallel_env(image_dtype="float32", image_layout="chw"))
    assert chw.observation_space("tracker_0") == spaces.Box(0.0, 1.0, (3, 64, 64), np.float32)
    obs, _ = base.reset(seed=5)
    other, _ = chw.reset(seed=5)
    for _ in range(20):
        assert chw.observation_space("tracker_0").contains(other["tracker_0"])
        np.testing.assert_allclose(other["tracker_0"], obs["tracker_0"].transpose(2, 0, 1) / 255.0, atol=1e-7)
        action = {"tracker_0": 12, "target_0": np.array([0.0, 0.05], np.float32)}  # both all but still
        obs, *_ = base.step(action)
        other, *_ = chw.step(action)


def test_state_matches_its_space_and_the_robots_at_every_step(closing):
    env = closing(setups.make_parallel_env("distractors", max_cycles=50))
    env.reset(seed=1)
    assert env.state_space.shape == ((2 + 3) * ROBOT_STATE_SIZE + 1,)
    steps = 0
    while env.agents:
        state = env.state()
        assert env.state_space.contains(state)
        for i, name in enumerate(env._world.robots):
            x, y, yaw = env._world.robots[name].pose2d()
            robot = state[ROBOT_STATE_SIZE * i: ROBOT_STATE_SIZE * (i + 1)]
            np.testing.assert_allclose(robot[POSITION], (x, y), atol=1e-6)
            np.testing.assert_allclose(robot[HEADING], (np.cos(yaw), np.sin(yaw)), atol=1e-6)
            wheels = np.array(env._world.robots[name].wheel_speeds_rad_s) / env.config.epuck.max_wheel_speed_rad_s
            np.testing.assert_allclose(robot[WHEELS], wheels, atol=1e-6)
        assert state[-1] == pytest.approx(steps / 50)
        env.step({"tracker_0": 12, "target_0": np.array([0.3, 0.3], np.float32)})
        steps += 1
    aec = parallel_to_aec(pz_activetrack.parallel_env())
    aec.reset(seed=0)
    assert aec.state().shape == pz_activetrack.parallel_env().state_space.shape
    aec.close()


def test_render_takes_the_mode_again(closing):
    env = closing(pz_activetrack.parallel_env(render_mode="rgb_array", render_size_px=96))
    env.reset(seed=0)
    assert env.render("rgb_array").shape == (96, 96, 3)  # as RLlib's ParallelPettingZooEnv calls it


@pytest.mark.parametrize("action", [3.0, np.float32(3.0), np.array(3.0), np.array([3.5])])
def test_discrete_actions_are_checked_as_gymnasium_checks_them(closing, action):
    """Gymnasium's Discrete rejects floats, even whole ones; so does the env."""
    env = closing(pz_activetrack.parallel_env())
    env.reset(seed=0)
    assert not env.action_space("tracker_0").contains(action)
    with pytest.raises(InvalidActionError, match="one integer"):
        env.step({"tracker_0": action, "target_0": np.zeros(2, np.float32)})
    for ok in (3, np.int64(3), np.array(3)):
        assert env.action_space("tracker_0").contains(ok)
        env.step({"tracker_0": ok, "target_0": np.zeros(2, np.float32)})

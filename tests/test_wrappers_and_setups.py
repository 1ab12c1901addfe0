"""The agent wrapper, saved-model policies, the Gymnasium view and the setups."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test
from PIL import Image
from stable_baselines3.common.env_checker import check_env

import pz_activetrack
from pz_activetrack import CheckpointError, InvalidActionError
from pz_activetrack.envs import setups
from pz_activetrack.envs.wrappers import PolicyAgentWrapper, derived_seed
from pz_activetrack.policies.sb3 import SB3Policy
from scripted_targets import ConstantWheels


class Recorder:
    """A policy that records what it is given and replays fixed wheel speeds."""

    def __init__(self, action):
        self.action = action
        self.seeds, self.observations = [], []

    def reset(self, seed=None):
        self.seeds.append(seed)

    def act(self, observation):
        self.observations.append(np.array(observation, copy=True))
        return self.action


def test_wrapper_removes_the_agent_and_feeds_it_from_the_policy(closing):
    recorder = Recorder(np.array([0.5, 0.5], np.float32))
    env = closing(PolicyAgentWrapper(pz_activetrack.parallel_env(), "target_0", recorder))
    assert env.possible_agents == ["tracker_0"]
    with pytest.raises(KeyError, match="driven by the wrapped policy"):
        env.observation_space("target_0")
    obs, infos = env.reset(seed=2)
    assert set(obs) == {"tracker_0"} and set(infos) == {"tracker_0"}
    assert recorder.seeds == [derived_seed(2, "target_0")]
    inner = env.unwrapped
    first_target_obs = inner._target_observation("target_0", inner._world.evaluate())
    before = inner._world.robots["target_0"].pose2d()
    obs, rewards, terms, truncs, infos = env.step({"tracker_0": 12})
    assert set(rewards) == {"tracker_0"}
    np.testing.assert_array_equal(recorder.observations[0], first_target_obs)  # its own observation
    after = inner._world.robots["target_0"].pose2d()
    travelled = math.hypot(after[0] - before[0], after[1] - before[1])
    assert travelled == pytest.approx(0.5 * 6.28 * 0.0205 * 0.032, rel=1e-3)  # it drove the policy's speeds
    assert env.last_policy_reward == pytest.approx(-rewards["tracker_0"])
    with pytest.raises(InvalidActionError, match="driven by the wrapped policy"):
        env.step({"tracker_0": 12, "target_0": np.zeros(2)})


@pytest.mark.fast
def test_seeds_derived_per_agent_are_stable():
    assert derived_seed(None, "target_0") is None
    assert derived_seed(5, "target_0") == derived_seed(5, "target_0")
    assert derived_seed(5, "target_0") != derived_seed(5, "tracker_0")
    assert derived_seed(5, "target_0") != derived_seed(6, "target_0")


@pytest.mark.parametrize("setup", ["setup1", "setup2", "obstacles"])
def test_pettingzoo_api_on_the_wrapped_setups(setup):
    parallel_api_test(setups.make_env(setup), num_cycles=200)


def test_pettingzoo_api_with_the_tracker_wrapped():
    tracker = Recorder(12)
    parallel_api_test(PolicyAgentWrapper(pz_activetrack.parallel_env(), "tracker_0", tracker), num_cycles=100)


def test_wrapper_rejects_unknown_agents_and_non_policies():
    with pytest.raises(KeyError, match="unknown agent"):
        PolicyAgentWrapper(pz_activetrack.parallel_env(), "referee", ConstantWheels())
    with pytest.raises(TypeError, match="reset\\(seed\\) and act\\(observation\\)"):
        PolicyAgentWrapper(pz_activetrack.parallel_env(), "target_0", object())


@pytest.mark.parametrize("setup", ["setup1", "setup2", "obstacles"])
@pytest.mark.parametrize("action_type", ["discrete", "continuous"])
def test_gymnasium_tracker_view_passes_sb3_check_env(setup, action_type, closing):
    env = closing(gymnasium.make(pz_activetrack.TRACKER_ENV_ID, setup=setup, action_type=action_type))
    check_env(env.unwrapped)
    obs, info = env.reset(seed=0)
    assert obs.shape == (64, 64, 3) and "distance_error" in info


@pytest.mark.fast
def test_setups_by_name():
    assert set(setups.PAPER_SETUPS) == {"setup1", "setup2", "obstacles"}
    assert set(setups.LADDER) <= set(setups.SETUPS) and set(setups.PAPER_SETUPS) <= set(setups.SETUPS)
    for name in setups.PAPER_SETUPS:  # the paper's setups keep the coloured robots and no randomisation
        world = setups.make_parallel_env(name).config.world
        assert world.robot_appearance == "coloured" and world.distractors == 0 and not world.randomization.enabled
    crowd = setups.make_parallel_env("crowd_test").config.world
    assert (crowd.robot_appearance, crowd.distractors, crowd.randomization.split) == ("epuck", 3, "test")
    assert crowd.obstacle_field is not None
    assert type(setups.target_policy("setup1")).__name__ == "ConstantWheels"
    assert setups.target_policy("setup2").period == 200
    assert type(setups.target_policy("obstacles")).__name__ == "ObstacleCourse"
    assert all(s.max_cycles == 1000 for s in setups.SETUPS.values())
    assert setups.make_parallel_env("setup1").config.world.obstacle_field is None
    assert setups.make_parallel_env("obstacles").config.world.obstacle_field is not None
    merged = setups.env_kwargs("obstacles", world={"arena_size_m": 8.0}, max_cycles=50)
    assert merged["world"]["arena_size_m"] == 8.0 and "obstacle_field" in merged["world"]
    assert merged["max_cycles"] == 50
    with pytest.raises(ValueError, match="unknown setup 'setup3'"):
        setups.make_env("setup3")


def test_obstacle_layouts_are_seeded_and_keep_the_start_clear(closing):
    env = closing(setups.make_parallel_env("obstacles"))
    layouts = {}
    for seed in (0, 1, 0):
        env.reset(seed=seed)
        world = env._world
        assert len(world.obstacles) == 30
        for name in ("tracker_0", "target_0"):
            x, y, _ = world.robots[name].pose2d()
            for o in world.obstacles:
                assert math.hypot(o.position_m[0] - x, o.position_m[1] - y) > 0.3
        layouts.setdefault(seed, []).append(world.obstacles)
    assert layouts[0][0] == layouts[0][1]
    assert layouts[0][0] != layouts[1][0]
    assert {o.shape for o in layouts[0][0]} == {"box", "cylinder"}


@pytest.mark.parametrize("setup", ["setup1", "setup2", "obstacles"])
def test_frame_of_each_setup(setup, artifacts, closing):
    """Saves a frame per setup for a person to look at (artifacts/tests/setup_*.png)."""
    env = closing(setups.make_env(setup, render_mode="rgb_array", render_size_px=480))
    obs, infos = env.reset(seed=4)
    for _ in range(60):
        if not env.agents:
            break
        obs, *_ = env.step({"tracker_0": 12})
    frame = env.render()
    Image.fromarray(frame).save(artifacts / f"setup_{setup}.png")
    red = (frame[..., 0] > 150) & (frame[..., 1] < 80) & (frame[..., 2] < 80)
    blue = (frame[..., 2] > 120) & (frame[..., 0] < 100)
    assert red.sum() > 30  # the target is in the picture
    if setup == "obstacles":
        assert blue.sum() > 100  # and so are obstacles


@pytest.fixture(scope="module")
def tiny_tracker_model(tmp_path_factory):
    """A PPO tracker trained for one short rollout: enough to exercise save and load."""
    from stable_baselines3 import PPO

    env = gymnasium.make(pz_activetrack.TRACKER_ENV_ID, setup="setup1", action_type="continuous", max_cycles=64)
    model = PPO("CnnPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    path = tmp_path_factory.mktemp("model") / "tracker.zip"
    model.save(path)
    env.close()
    return path


def test_sb3_policy_swaps_a_learned_tracker_in(tiny_tracker_model, closing):
    env = closing(pz_activetrack.parallel_env(action_type="continuous"))
    tracker = SB3Policy(tiny_tracker_model, observation_space=env.observation_space("tracker_0"),
                        action_space=env.action_space("tracker_0"))
    wrapped = closing(PolicyAgentWrapper(env, "tracker_0", tracker))  # the target is now the learner
    assert wrapped.possible_agents == ["target_0"]
    obs, _ = wrapped.reset(seed=0)
    action = tracker.act(wrapped._observation)
    assert action.shape == (2,) and np.abs(action).max() <= 1.0
    wrapped.step({"target_0": np.zeros(2, np.float32)})
    # deterministic: the same observation gives the same action
    np.testing.assert_array_equal(tracker.act(wrapped._observation), tracker.act(wrapped._observation))


def test_sb3_policy_errors(tiny_tracker_model, tmp_path, closing):
    with pytest.raises(CheckpointError, match="no model at"):
        SB3Policy(tmp_path / "missing.zip")
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes(tiny_tracker_model.read_bytes()[:500])
    with pytest.raises(CheckpointError, match="not a readable PPO checkpoint"):
        SB3Policy(corrupt)
    env = closing(pz_activetrack.parallel_env(action_type="discrete"))
    with pytest.raises(CheckpointError, match="action space"):
        SB3Policy(tiny_tracker_model, action_space=env.action_space("tracker_0"))

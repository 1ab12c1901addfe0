"""Reward formulas (paper Eqs. 2-6) against hand-computed values, and in the env."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pz_activetrack
from pz_activetrack.config import EnvConfig
from pz_activetrack.envs.rewards import HintConstants, hint_reward, tracking_reward
from pz_activetrack.envs.tracking_error import angle_error_rad, distance_error_m


@pytest.mark.fast
def test_distance_error_is_absolute_offset_from_safe_distance():
    assert distance_error_m(0.25, 0.2) == pytest.approx(0.05)
    assert distance_error_m(0.15, 0.2) == pytest.approx(0.05)
    assert distance_error_m(0.2, 0.2) == 0.0


@pytest.mark.fast
def test_angle_error_is_absolute_wrapped_bearing():
    assert angle_error_rad(0.3) == pytest.approx(0.3)
    assert angle_error_rad(-0.3) == pytest.approx(0.3)
    assert angle_error_rad(2 * math.pi + 0.1) == pytest.approx(0.1)
    assert angle_error_rad(math.pi - 1e-9) == pytest.approx(math.pi)


@pytest.mark.parametrize(
    "reward, e_d, e_a, prev_d, prev_a, r_d, r_a",
    [
        # negative: -e
        ("negative", 0.03, 0.2, 0.0, 0.0, -0.03, -0.2),
        # td: e(t-1) - e(t)
        ("td", 0.03, 0.2, 0.05, 0.1, 0.02, -0.1),
        # hint: within margin -> c_g = 1 (distance 0.04 < 0.05 m), angle decreased -> c_m = 0.5
        ("hint", 0.04, 0.2, 0.01, 0.3, 1.0, 0.5),
        # hint: outside margin and not decreasing -> c_p = -1.2 for both
        ("hint", 0.08, 0.2, 0.08, 0.1, -1.2, -1.2),
    ],
)
@pytest.mark.fast
def test_reward_terms_by_hand(reward, e_d, e_a, prev_d, prev_a, r_d, r_a):
    terms = tracking_reward(EnvConfig(reward=reward), e_d, e_a, prev_d, prev_a)
    assert terms.distance == pytest.approx(r_d)
    assert terms.angle == pytest.approx(r_a)
    assert terms.total == pytest.approx(r_d + r_a)


@pytest.mark.fast
def test_hint_margin_is_strict_and_goal_beats_progress():
    c = HintConstants()
    assert hint_reward(0.05, 0.1, 0.05, c) == 0.5  # e == margin is not "< margin"
    assert hint_reward(0.049, 0.01, 0.05, c) == 1.0  # in the margin even though it grew
    assert hint_reward(0.2, 0.2, 0.05, c) == -1.2  # equal is not a decrease


@pytest.mark.parametrize("reward", ["negative", "hint", "td"])
def test_env_reward_terms_sum_to_reward(reward, closing):
    env = closing(pz_activetrack.parallel_env(reward=reward, action_type="continuous", max_cycles=60))
    obs, infos = env.reset(seed=3)
    rng = np.random.default_rng(0)
    previous = (infos["tracker_0"]["distance_error"], infos["tracker_0"]["angle_error"])
    while env.agents:
        actions = {a: rng.uniform(-0.3, 0.3, 2).astype(np.float32) for a in env.agents}
        obs, rewards, terms, truncs, infos = env.step(actions)
        info = infos["tracker_0"]
        assert info["reward_distance"] + info["reward_angle"] == pytest.approx(rewards["tracker_0"], abs=1e-12)
        assert rewards["target_0"] == pytest.approx(-rewards["tracker_0"])  # zero-sum by default
        expected = tracking_reward(env.config, info["distance_error"], info["angle_error"], *previous)
        assert rewards["tracker_0"] == pytest.approx(expected.total)
        assert info["distance_error"] == pytest.approx(abs(info["distance_m"] - 0.2))
        assert info["angle_error"] == pytest.approx(abs(info["bearing_rad"]))
        previous = (info["distance_error"], info["angle_error"])


def test_target_reward_scale_is_configurable(closing):
    env = closing(pz_activetrack.parallel_env(target_reward_scale=0.5, reward="negative"))
    env.reset(seed=0)
    _, rewards, *_ = env.step({"tracker_0": 12, "target_0": np.zeros(2, np.float32)})
    assert rewards["target_0"] == pytest.approx(0.5 * rewards["tracker_0"])
    assert rewards["tracker_0"] < 0

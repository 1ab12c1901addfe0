"""The target's optional observations (a ray scan, the tracker's view) and the target's
touch rule: laid out as documented, valid PettingZoo envs, off by default, clear errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, seed_test

import pz_activetrack
from pz_activetrack.config import EnvConfig, TargetObservationConfig
from pz_activetrack.envs import setups
from pz_activetrack.exceptions import ConfigError, UnknownOptionError
from scripted_targets import observation as layout

N_IR = 8
SCAN_AND_VIEW = {"scan_rays": 16, "tracker_view": True}


def test_the_default_target_observation_is_the_15_vector(closing):
    env = closing(setups.make_parallel_env("crowd_train"))
    assert env.observation_space("target_0").shape == (15,)


@pytest.mark.parametrize("level", ["crowd_train", "obstacles"])
def test_pettingzoo_api_and_seeding_with_scan_and_tracker_view(level):
    env = setups.make_parallel_env(level, max_cycles=100, target_observation=SCAN_AND_VIEW)
    assert env.observation_space("target_0").shape == (15 + 2 * 16 + 2,)
    parallel_api_test(env, num_cycles=100)
    seed_test(lambda: pz_activetrack.env(**setups.env_kwargs(level, max_cycles=50,
                                                             target_observation=SCAN_AND_VIEW)), num_cycles=50)


def _target_frame(obs: np.ndarray) -> tuple[float, float]:
    x, y = obs[layout.TRACKER_XY]
    return math.hypot(x, y), math.atan2(y, x)


def test_the_scan_sees_the_walls_at_their_distance_and_the_tracker_as_a_robot(closing):
    rays, reach = 64, 1.0
    arena = 1.2
    env = closing(setups.make_parallel_env("setup1", world={"arena_size_m": arena},
                                           target_observation={"scan_rays": rays, "scan_range_m": reach}))
    obs, _ = env.reset(seed=5)
    scan = obs["target_0"][layout.scan_slice(N_IR, rays)].reshape(rays, 2)
    world = env.unwrapped._world
    x, y, yaw = world.pose("target_0")
    radius = env.unwrapped.config.epuck.body_radius_m
    tracker_distance, tracker_bearing = _target_frame(obs["target_0"])
    toward_tracker = round(tracker_bearing / (2 * math.pi / rays)) % rays
    assert scan[toward_tracker, 1] == 1.0  # the ray toward the tracker hits a robot ...
    hit = (1 - scan[toward_tracker, 0]) * reach
    assert tracker_distance - 2 * radius - 0.02 < hit < tracker_distance  # ... at its rim, within its radius
    half = arena / 2
    walls_checked = 0
    for i in range(rays):
        if abs(i - toward_tracker) % rays in (0, 1, 2, rays - 1, rays - 2):
            continue  # rays that may graze the tracker
        angle = yaw + 2 * math.pi * i / rays
        dx, dy = math.cos(angle), math.sin(angle)
        to_wall = min((half - x) / dx if dx > 0 else (-half - x) / dx if dx < 0 else math.inf,
                      (half - y) / dy if dy > 0 else (-half - y) / dy if dy < 0 else math.inf) - radius
        if to_wall < reach - 0.01:
            assert scan[i, 1] == 0.0
            assert (1 - scan[i, 0]) * reach == pytest.approx(to_wall, abs=2e-3)
            walls_checked += 1
        elif to_wall > reach + 0.01:
            assert tuple(scan[i]) == (0.0, 0.0)  # nothing within range
    assert walls_checked > 20


def test_the_tracker_view_is_the_frames_pixels_and_visible_fraction(closing):
    env = closing(setups.make_parallel_env("crowd_train", target_observation=SCAN_AND_VIEW))
    obs, infos = env.reset(seed=2)
    rng = np.random.default_rng(0)
    seen_lost = False
    for _ in range(300):
        view = obs["target_0"][layout.tracker_view_slice(N_IR, 16)]
        info = infos["target_0"]
        assert view[0] == pytest.approx(math.log1p(info["target_pixels"]) / math.log1p(64 * 64), rel=1e-6)
        assert view[1] == pytest.approx(info["target_visible_fraction"], rel=1e-6)
        if not env.agents:
            break
        obs, _, terminations, _, infos = env.step({"tracker_0": env.action_space("tracker_0").sample(),
                                                   "target_0": rng.uniform(-1, 1, 2).astype(np.float32)})
        seen_lost |= terminations["tracker_0"]
    assert seen_lost  # random tracker actions lose the target, so a view near 0 was checked too


def test_touching_the_tracker_costs_the_touch_penalty(closing):
    kwargs = {"target_reward": {"touch_penalty": 3.0}, "lost_min_pixels": 0}
    penalised, free = (closing(setups.make_parallel_env("setup1", **k))
                       for k in (kwargs, {"lost_min_pixels": 0}))
    differences = []
    for env in (penalised, free):
        env.reset(seed=0)
        rewards = []
        for _ in range(80):  # the tracker drives into the target, which stands still: contact either way
            _, r, *_ = env.step({"tracker_0": 24, "target_0": np.array([0.0, 0.0], np.float32)})
            rewards.append(r["target_0"])
        differences.append(np.array(rewards))
    touching = differences[1] - differences[0]
    assert set(np.round(touching, 9)) <= {0.0, 3.0}
    assert (np.round(touching, 9) == 3.0).sum() > 10  # it was in contact for many steps, and paid each


@pytest.mark.parametrize("bad, message", [
    ({"scan_rays": -1}, "scan_rays must be an integer in"),
    ({"scan_rays": 2.5}, "scan_rays must be an integer in"),
    ({"scan_rays": 10_000}, "scan_rays must be an integer in"),
    ({"scan_range_m": 0.0}, "scan_range_m"),
    ({"tracker_view": "yes"}, "tracker_view must be True or False"),
])
def test_bad_target_observation_settings_are_clear_errors(bad, message):
    with pytest.raises(ConfigError, match=message):
        EnvConfig.from_kwargs(target_observation=bad)


def test_an_unknown_target_observation_option_names_the_valid_ones():
    with pytest.raises(UnknownOptionError, match="scan_rays"):
        EnvConfig.from_kwargs(target_observation={"camera": True})


def test_the_config_round_trips_through_json():
    config = EnvConfig.from_kwargs(target_observation=SCAN_AND_VIEW)
    assert EnvConfig.from_dict(config.to_dict()) == config
    assert config.target_observation == TargetObservationConfig(scan_rays=16, tracker_view=True)

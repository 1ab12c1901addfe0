"""The ladder's levels: look-alike robots, distractors, domain randomisation; each is a
valid, deterministic PettingZoo env, and bad settings are clear errors."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, seed_test

import pz_activetrack
from pz_activetrack.config import EnvConfig, ObstacleSpec
from pz_activetrack.envs import setups
from pz_activetrack.exceptions import ConfigError

sys.path.insert(0, str(Path(__file__).parent))
from rollout_digest import rollout_digest  # noqa: E402

HELPER = Path(__file__).parent / "rollout_digest.py"
NEW_LEVELS = [name for name in setups.SETUPS if name not in setups.PAPER_SETUPS]


@pytest.mark.parametrize("level", NEW_LEVELS)
def test_pettingzoo_api_and_seeding_on_every_level(level):
    parallel_api_test(setups.make_parallel_env(level, max_cycles=120), num_cycles=120)
    seed_test(lambda: pz_activetrack.env(**setups.env_kwargs(level, max_cycles=60)), num_cycles=60)


def test_same_seed_is_bitwise_the_same_episode_across_processes_with_randomisation_and_distractors():
    here = rollout_digest("continuous", 3, 200, setup="crowd_test")
    done = subprocess.run([sys.executable, str(HELPER), "continuous", "3", "200", "crowd_test"],
                          capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == here
    assert rollout_digest("continuous", 4, 200, setup="crowd_test") != here


def test_randomised_looks_differ_between_episodes_and_splits(closing):
    env = closing(setups.make_parallel_env("randomized_train"))
    looks = []
    for seed in range(4):
        env.reset(seed=seed)
        looks.append(env.unwrapped._world.appearance)
    assert len({look.texture_family + str(look.wall_rgba) for look in looks}) == 4
    env.reset(seed=2)
    assert env.unwrapped._world.appearance == looks[2]  # the same seed, the same look
    test = closing(setups.make_parallel_env("randomized_test"))
    test.reset(seed=2)
    assert test.unwrapped._world.appearance.texture_family not in {look.texture_family for look in looks}


def test_a_frame_draws_its_camera_noise_once_however_often_it_is_requested(closing):
    """The world draws a frame's pixel noise while it renders; asking for the same frame again
    before reading it keeps that draw, so the noise stream (and every later frame) stays the one
    a single request gives, and a new episode drops a draw nobody read."""
    once, twice = (closing(setups.make_parallel_env("randomized_test")) for _ in range(2))
    for env in (once, twice):
        env.reset(seed=7)
    for _ in range(3):
        once.unwrapped._world.request_view()
        for _ in range(2):
            twice.unwrapped._world.request_view()
        a, b = once.unwrapped._world.read_views(), twice.unwrapped._world.read_views()
        assert np.array_equal(a["tracker_0"].image, b["tracker_0"].image)
    twice.unwrapped._world.request_view()  # never read
    first, _ = once.reset(seed=8)
    second, _ = twice.reset(seed=8)
    assert np.array_equal(first["tracker_0"], second["tracker_0"])


def test_distractor_pixels_are_counted_apart_from_the_target(closing):
    """A distractor parked between the tracker and the target hides it: its pixels count
    as distractor pixels, the target's drop, in the mask alpha as in the segmentation."""
    counts = {}
    for mask in (True, False):
        env = closing(pz_activetrack.parallel_env(world={"distractors": 1}, camera={"target_mask_in_alpha": mask}))
        env.reset(seed=0)
        world = env._world
        world.robots["tracker_0"].place(0.0, 0.0, 0.0)
        world.robots["target_0"].place(0.5, 0.0, 0.0)
        world.robots["distractor_0"].place(5.0 - 0.2, 4.0, 0.0)  # far away first
        _, _, _, _, infos = env.step({"tracker_0": 12, "target_0": np.zeros(2, np.float32)})
        free = infos["tracker_0"]
        world.robots["distractor_0"].place(0.25, 0.0, 0.0)
        _, _, _, _, infos = env.step({"tracker_0": 12, "target_0": np.zeros(2, np.float32)})
        counts[mask] = (free, infos["tracker_0"])
    for free, hidden in counts.values():
        assert free["distractor_pixels"] == 0 and free["target_pixels"] > 50  # ~80 px at 0.5 m
        assert hidden["distractor_pixels"] > 300 and hidden["target_pixels"] < free["target_pixels"] / 2
        assert free["target_visible_fraction"] == 1.0 and hidden["target_visible_fraction"] < 0.5
    assert counts[True][1]["distractor_pixels"] == counts[False][1]["distractor_pixels"]


def test_target_visible_fraction_behind_an_obstacle_and_out_of_view(closing):
    wall = ObstacleSpec("box", (0.4, 0.0), (0.04, 0.3, 0.1))
    env = closing(pz_activetrack.parallel_env(world={"obstacles": (wall,)}, lost_min_pixels=0))
    env.reset(seed=0)
    world = env._world
    world.robots["tracker_0"].place(0.0, 0.0, 0.0)
    fractions = []
    for x, y in [(0.3, 0.0), (0.6, 0.0), (0.0, 0.5)]:  # in front of the wall, behind it, beside the tracker
        world.robots["target_0"].place(x, y, 0.0)
        _, _, _, _, infos = env.step({"tracker_0": 12, "target_0": np.zeros(2, np.float32)})
        fractions.append(infos["tracker_0"]["target_visible_fraction"])
    assert fractions == [1.0, 0.0, 0.0]


@pytest.mark.fast
@pytest.mark.parametrize("world, match", [
    ({"distractors": -1}, "distractors must be an int in"),
    ({"distractors": 2.5}, "distractors must be an int in"),
    ({"robot_appearance": "shiny"}, "robot_appearance must be one of"),
    ({"randomization": {"split": "validation"}}, "split must be one of"),
    ({"randomization": {"split": "train", "texture_families": ("marble",)}}, "marble"),
    ({"randomization": {"splitt": "train"}}, "unknown RandomizationConfig option"),
    ({"distractor_start_ring_m": (0.9, 0.4)}, "distractor_start_ring_m"),
])
def test_bad_ladder_settings_are_clear_errors(world, match):
    with pytest.raises(ConfigError, match=match):
        EnvConfig.from_kwargs(world=world)


@pytest.mark.fast
def test_unknown_distractor_policy_is_a_clear_error():
    with pytest.raises(ConfigError, match="distractor_policy must be one of"):
        pz_activetrack.parallel_env(world={"distractors": 1, "distractor_policy": "teleport"})

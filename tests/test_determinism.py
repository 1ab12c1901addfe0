"""Same seed and actions give bitwise identical episodes, in and across processes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import pz_activetrack
from pz_activetrack.envs import setups

sys.path.insert(0, str(Path(__file__).parent))
from rollout_digest import rollout_digest  # noqa: E402

HELPER = Path(__file__).parent / "rollout_digest.py"
STEPS = 300


@pytest.mark.parametrize("action_type", ["discrete", "continuous"])
def test_same_seed_same_episode_in_one_process(action_type):
    first = rollout_digest(action_type, 7, STEPS)
    assert rollout_digest(action_type, 7, STEPS) == first
    assert rollout_digest(action_type, 8, STEPS) != first


def test_reset_reuses_scene_without_changing_episodes(closing):
    """An env that ran other episodes reproduces a fresh env's episode exactly."""
    fresh = rollout_digest("continuous", 11, STEPS)
    env = closing(pz_activetrack.parallel_env(action_type="continuous"))
    rollout_digest("continuous", 3, STEPS, env=env)
    rollout_digest("continuous", 4, 50, env=env)
    assert rollout_digest("continuous", 11, STEPS, env=env) == fresh


@pytest.mark.parametrize("setup", ["obstacles", "crowd_test"])
def test_new_obstacle_layouts_in_a_used_env_play_a_fresh_envs_episodes(setup, closing):
    """A random obstacle field draws a new layout every reset (and ``crowd_test`` a new look),
    for which the env's world builds a new scene: each episode of a run is the one a fresh env
    plays."""
    env = closing(setups.make_parallel_env(setup, action_type="continuous"))
    in_a_row = [rollout_digest("continuous", seed, 150, env=env) for seed in (2, 3, 4)]
    assert in_a_row == [rollout_digest("continuous", seed, 150, setup=setup) for seed in (2, 3, 4)]
    assert len(set(in_a_row)) == 3


def test_same_seed_same_episode_across_processes():
    here = rollout_digest("discrete", 5, STEPS)
    digests = []
    for threads in ("1", "2"):
        result = subprocess.run(
            [sys.executable, str(HELPER), "discrete", "5", str(STEPS)],
            capture_output=True, text=True, timeout=300,
            env={**os.environ, "OMP_NUM_THREADS": threads},
        )
        assert result.returncode == 0, result.stderr
        digests.append(result.stdout.strip())
    assert digests == [here, here]


RECORDED = json.loads((Path(__file__).parent / "data" / "episode_digests.json").read_text())["digests"]


@pytest.mark.parametrize("case", sorted(RECORDED))
def test_ladder_levels_play_the_recorded_episodes(case):
    """The ladder's tables (results/ladder) and the team results were made with these
    episodes: any change to the scene, the rendering (the one-pass shader), the camera
    model or the order of random draws that alters one bit of an observation, reward or
    info shows here. The digests were recorded on lavapipe; another Vulkan driver may
    rasterise differently, which is why the paper-table replay (test_replay.py) and
    this test are read on the CI machine's lavapipe."""
    setup, seed = case.split()
    assert rollout_digest("continuous", int(seed), STEPS, setup=setup) == RECORDED[case]

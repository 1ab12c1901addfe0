"""Teams of trackers and targets: valid PettingZoo envs in which agents leave, fixed pairs
and coverage, the global state, start poses, determinism."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, seed_test
from pettingzoo.utils import parallel_to_aec

import pz_activetrack
from pz_activetrack.envs import setups
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.vector.arenas import ArenaBatch

sys.path.insert(0, str(Path(__file__).parent))
from rollout_digest import rollout_digest  # noqa: E402

HELPER = Path(__file__).parent / "rollout_digest.py"
SIZES = [(1, 1), (2, 2), (4, 2), (4, 4)]


@pytest.mark.parametrize("n, m", SIZES)
@pytest.mark.parametrize("assignment", ["fixed", "coverage"])
def test_pettingzoo_tests_pass_for_every_team_size(n, m, assignment):
    kwargs = dict(n_trackers=n, n_targets=m, assignment=assignment, max_cycles=150)
    parallel_api_test(pz_activetrack.parallel_env(**kwargs), num_cycles=150)
    api_test(parallel_to_aec(pz_activetrack.parallel_env(**kwargs)), num_cycles=100)
    seed_test(lambda: pz_activetrack.env(**kwargs), num_cycles=60)


def _random_episode(env, seed):
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    history = []
    while env.agents:
        agents = list(env.agents)
        actions = {a: (int(rng.integers(25)) if a.startswith("tracker") else rng.uniform(-0.5, 0.5, 2).astype(
            np.float32)) for a in agents}
        obs, rewards, terms, truncs, infos = env.step(actions)
        assert set(obs) == set(rewards) == set(terms) == set(truncs) == set(infos) == set(agents)
        assert env.state_space.contains(env.state())
        history.append((agents, rewards, terms, truncs, infos))
    return history


def test_fixed_pairs_trackers_leave_one_by_one_and_targets_after_their_followers(closing):
    env = closing(pz_activetrack.parallel_env(n_trackers=4, n_targets=2, max_cycles=300))
    left_early = False
    for seed in range(3):
        history = _random_episode(env, seed)
        gone: set[str] = set()
        for agents, rewards, terms, truncs, infos in history:
            assert not gone & set(agents)  # no step dict for agents that left
            for tracker in (a for a in agents if a.startswith("tracker")):
                info = infos[tracker]
                assert rewards[tracker] == pytest.approx(info["reward_distance"] + info["reward_angle"])
                assert terms[tracker] == (info["lost_steps"] >= 1)
            for target in (a for a in agents if a.startswith("target")):
                j = int(target.split("_")[1])
                followers = [f"tracker_{i}" for i in range(4) if i % 2 == j]
                alive = [t for t in followers if t in agents]
                assert terms[target] == all(terms[t] for t in alive)
                info = infos[target]
                assert rewards[target] == pytest.approx(info["reward_zero_sum"] + info["reward_shaping"])
                assert info["reward_zero_sum"] == pytest.approx(-np.mean([rewards[t] for t in alive]))
            gone |= {a for a in agents if terms[a] or truncs[a]}
            left_early |= bool(gone) and len(gone) < 6 and not any(truncs.values())
    assert left_early, "no episode in which some agents left before the others"


def test_coverage_shares_one_team_reward_and_ends_for_everyone_at_once(closing):
    env = closing(pz_activetrack.parallel_env(n_trackers=4, n_targets=2, assignment="coverage", max_cycles=200))
    history = _random_episode(env, 1)
    for agents, rewards, terms, truncs, infos in history:
        assert len({rewards[a] for a in agents if a.startswith("tracker")}) == 1  # one team reward
        team = rewards["tracker_0"]
        assert team == pytest.approx(infos["tracker_0"]["reward_distance"] + infos["tracker_0"]["reward_angle"])
        assert all(rewards[a] == pytest.approx(-team) for a in agents if a.startswith("target"))
        assert len({terms[a] for a in agents}) == 1 and len({truncs[a] for a in agents}) == 1


@pytest.mark.parametrize("n, m", [(2, 2), (4, 2), (4, 4), (3, 1)])
def test_start_poses_do_not_overlap_and_every_tracker_faces_its_target(closing, n, m):
    env = closing(pz_activetrack.parallel_env(n_trackers=n, n_targets=m))
    for seed in range(10):
        _, infos = env.reset(seed=seed)
        poses = [robot.pose2d() for robot in env._world.robots.values()]
        gaps = [math.hypot(a[0] - b[0], a[1] - b[1]) for i, a in enumerate(poses) for b in poses[i + 1:]]
        assert min(gaps) > 2 * env.config.epuck.body_radius_m + 0.02
        for i in range(n):
            info = infos[f"tracker_{i}"]
            assert abs(info["bearing_rad"]) < 0.2 and info["target_pixels"] > 200
            assert 0.17 < info["distance_m"] < 0.23


def test_team_setups_by_name_and_the_default_is_one_pair():
    assert pz_activetrack.parallel_env().possible_agents == ["tracker_0", "target_0"]
    env = setups.make_parallel_env("teams_4v2")
    assert env.possible_agents == ["tracker_0", "tracker_1", "tracker_2", "tracker_3", "target_0", "target_1"]
    assert env.config.assignment == "coverage"
    assert setups.make_env("teams_2v2").possible_agents == ["tracker_0", "tracker_1"]  # targets scripted


def test_two_processes_play_the_same_2v2_episode():
    here = rollout_digest("discrete", 9, 200, setup="teams_2v2")
    done = subprocess.run([sys.executable, str(HELPER), "discrete", "9", "200", "teams_2v2"], capture_output=True,
                          text=True, timeout=300, env=dict(os.environ))
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == here


def test_targets_nobody_follows_leave_with_the_last_tracker(closing):
    env = closing(pz_activetrack.parallel_env(n_trackers=1, n_targets=3, max_cycles=400))
    for seed in range(2):
        history = _random_episode(env, seed)
        agents, rewards, terms, truncs, _ = history[-1]
        assert set(agents) == {"tracker_0", "target_0", "target_1", "target_2"}  # all leave at the same step
        assert rewards["target_1"] == rewards["target_2"] == 0.0
        assert all(terms.values()) or all(truncs.values())


def test_vector_envs_refuse_teams():
    """Vector envs give one tracker's view per arena: a team config is refused with advice."""
    with pytest.raises(ConfigError, match="one tracker and one target per arena"):
        ArenaBatch("teams_2v2", 2)

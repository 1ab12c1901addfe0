"""Many arenas in one process, and the Gymnasium vector env of arenas in worker processes: the same
episodes as separate envs, autoreset, the asynchronous mode, the SB3 adapters, errors."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from pz_activetrack.envs import setups
from pz_activetrack.envs.gym_tracker import TrackerEnv
from pz_activetrack.exceptions import ConfigError, EpisodeStateError, InvalidActionError
from pz_activetrack.rendering import awake
from pz_activetrack.vector.arenas import ArenaBatch
from pz_activetrack.vector.vector_env import VectorEnvOptions, make_vector_env


@pytest.mark.parametrize("setup", ["setup2", "obstacles"])
def test_arenas_play_the_episodes_of_separate_envs(setup, closing):
    n, steps, seed = 3, 14, 7
    kwargs = {"action_type": "continuous", "max_cycles": 6}
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    venv = closing(ArenaBatch(setup, num_envs=n, seed=seed, **kwargs))
    images, _ = venv.reset()
    batched = [(images.copy(), None, None, None)]
    for t in range(steps):
        images, rewards, terminated, truncated, infos = venv.step(actions[t])
        batched.append((images.copy(), rewards.copy(), terminated | truncated,
                        [info.get("final_obs") for info in infos]))
    venv.close()
    for i in range(n):
        env = closing(setups.make_env(setup, **kwargs))
        obs, _ = env.reset(seed=seed + i)
        assert np.array_equal(obs["tracker_0"], batched[0][0][i])
        for t in range(steps):
            obs, rew, term, trunc, _ = env.step({"tracker_0": actions[t, i]})
            done = term["tracker_0"] or trunc["tracker_0"]
            assert rew["tracker_0"] == pytest.approx(batched[t + 1][1][i], abs=1e-6)
            assert done == batched[t + 1][2][i]
            if done:  # the vector env returned the next episode's first frame, and the last one aside
                assert np.array_equal(obs["tracker_0"], batched[t + 1][3][i])
                obs, _ = env.reset()
            assert np.array_equal(obs["tracker_0"], batched[t + 1][0][i])


def test_vector_env_errors(closing):
    with pytest.raises(ValueError, match="num_envs"):
        ArenaBatch(num_envs=0)
    venv = closing(ArenaBatch(num_envs=2, max_cycles=5))
    with pytest.raises(RuntimeError, match="reset"):
        venv.step([0, 0])
    venv.reset()
    with pytest.raises(ValueError, match="one action per arena"):
        venv.step([0])


def test_both_backends_give_sb3_the_same_steps_through_one_adapter(closing):
    """SuperSuit's vector env (in Gymnasium's same-step convention) and make_vector_env's
    workers, each through SB3VecEnv: the same frames, rewards, dones and infos, the
    finished episode's own last info with its last frame."""
    from train.envs import SB3VecEnv, SuperSuitVectorEnv, make_vec_env

    kwargs = {"action_type": "discrete", "max_cycles": 5}
    supersuit = closing(make_vec_env("setup1", kwargs, n_envs=2, n_cpus=1, seed=3))
    workers = closing(make_vec_env("setup1", kwargs, n_envs=2, n_cpus=2, seed=3, backend="workers"))
    assert isinstance(supersuit, SB3VecEnv) and isinstance(workers, SB3VecEnv)
    assert isinstance(supersuit.venv, SuperSuitVectorEnv) and workers.venv.num_workers == 2
    for venv in (supersuit, workers):
        assert venv.venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert supersuit.observation_space == workers.observation_space
    assert np.array_equal(supersuit.reset(), workers.reset())
    assert supersuit.reset_infos == workers.reset_infos and "step" in supersuit.reset_infos[0]
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(12):
        actions = rng.integers(25, size=2)
        a, b = supersuit.step(actions), workers.step(actions)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
        for out in (a, b):
            assert out[1].dtype == np.float32 and out[2].dtype == bool
        for done, info_a, info_b in zip(a[2], a[3], b[3], strict=True):
            frame_a, frame_b = info_a.pop("terminal_observation", None), info_b.pop("terminal_observation", None)
            assert info_a == info_b and (frame_a is None) == (frame_b is None) == (not done)
            if done:
                assert np.array_equal(frame_a, frame_b) and info_a["TimeLimit.truncated"]
                assert info_a["step"] == 5 and info_a["reset_info"]["step"] == 0  # the finished episode's own
                ends += 1
    assert ends >= 4  # both copies reached max_cycles twice
    with pytest.raises(ConfigError, match="backend"):
        make_vec_env("setup1", kwargs, backend="arenas")
    with pytest.raises(ConfigError, match="same-step"):
        SB3VecEnv(gymnasium.vector.SyncVectorEnv([lambda: TrackerEnv("setup1")]))


# ---------------------------------------------------------------- the Gymnasium vector env (worker processes)


def _assert_same_infos(ours: dict, reference: dict, where) -> None:
    assert set(ours) == set(reference), where
    for key, value in reference.items():
        if isinstance(value, dict):
            _assert_same_infos(ours[key], value, (where, key))
        elif value.dtype == object:  # final_obs: frames, None for the envs that did not end
            assert [v is None for v in ours[key]] == [v is None for v in value], (where, key)
            assert all(np.array_equal(a, b) for a, b in zip(ours[key], value, strict=True) if b is not None)
        else:
            assert ours[key].dtype == value.dtype and np.array_equal(ours[key], value), (where, key)


@pytest.mark.parametrize("num_workers", [1, 2])
def test_vector_env_plays_the_episodes_of_separate_envs(num_workers, closing):
    """Env i plays the episodes of its own env reset with seed + i, then autoreset with no
    seed: Gymnasium's same-step SyncVectorEnv of separate TrackerEnvs, compared on every
    observation, reward, flag and info (3 envs: 2 + 1 arenas with 2 workers)."""
    n, steps, seed = 3, 14, 7
    kwargs = {"action_type": "continuous", "max_cycles": 6}
    ours = closing(make_vector_env("setup2", n, num_workers, **kwargs))
    assert ours.num_workers == num_workers and ours.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    reference = closing(gymnasium.vector.SyncVectorEnv(
        [lambda: TrackerEnv("setup2", **kwargs) for _ in range(n)], autoreset_mode=AutoresetMode.SAME_STEP))
    assert ours.observation_space == reference.observation_space
    assert ours.action_space == reference.action_space
    obs, infos = ours.reset(seed=seed)
    ref_obs, ref_infos = reference.reset(seed=seed)
    assert np.array_equal(obs, ref_obs)
    _assert_same_infos(infos, ref_infos, "reset")
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    ends = 0
    for t in range(steps):
        got, want = ours.step(actions[t]), reference.step(actions[t])
        for a, b in zip(got[:4], want[:4], strict=True):
            assert np.array_equal(a, b), t
        _assert_same_infos(got[4], want[4], t)
        ends += int((got[2] | got[3]).sum())
    assert ends == 2 * n  # every env reached max_cycles twice
    assert ours.get_attr("_step") == tuple(env.unwrapped.multi_agent_env.unwrapped._step for env in reference.envs)


def test_vector_env_asynchronous_mode_steps_each_env_as_a_separate_env(closing):
    """send/recv with batch_size = one worker's envs: each env still plays its own
    episodes with its own actions, whatever order the workers finish in."""
    n, seed, kwargs = 4, 11, {"action_type": "discrete", "max_cycles": 4}
    venv = closing(make_vector_env("setup1", n, 2, options=VectorEnvOptions(batch_size=2), **kwargs))
    obs, _ = venv.reset(seed=seed)
    frames = {i: [obs[i]] for i in range(n)}
    actions = {i: [] for i in range(n)}
    rewards = {i: [] for i in range(n)}
    rng = np.random.default_rng(3)
    ids = np.arange(n)
    for _ in range(14):
        chosen = rng.integers(25, size=len(ids))
        venv.send(chosen, ids)
        for i, a in zip(ids, chosen, strict=True):
            actions[i].append(int(a))
        obs, rew, _, _, infos, ids = venv.recv()
        assert sorted(ids.tolist()) in ([0, 1], [2, 3]) and len(rew) == 2 and infos["step"].shape == (2,)
        for k, i in enumerate(ids):
            frames[i].append(obs[k])
            rewards[i].append(rew[k])
    for i in range(n):
        env = closing(setups.make_env("setup1", **kwargs))
        first, _ = env.reset(seed=seed + i)
        assert np.array_equal(first["tracker_0"], frames[i][0])
        for t, action in enumerate(actions[i][:len(rewards[i])]):
            out, rew, term, trunc, _ = env.step({"tracker_0": action})
            if term["tracker_0"] or trunc["tracker_0"]:
                out, _ = env.reset()
            assert rew["tracker_0"] == pytest.approx(rewards[i][t], abs=1e-9)
            assert np.array_equal(out["tracker_0"], frames[i][t + 1]), (i, t)
    assert sum(len(r) for r in rewards.values()) == 2 * 14


def test_actions_of_any_form_play_the_same_steps_and_keep_the_envs_checks(closing):
    """Action arrays of the space's kind go to the workers through shared memory, anything
    else as it is: float32 and float64 arrays and lists give the same steps, and a float
    array for a Discrete space is the env's error, not cast to integers on the way."""
    kwargs, seed = {"action_type": "continuous", "max_cycles": 4}, 5
    a = closing(make_vector_env("setup2", 2, 2, **kwargs))
    b = closing(make_vector_env("setup2", 2, 2, **kwargs))
    assert np.array_equal(a.reset(seed=seed)[0], b.reset(seed=seed)[0])
    actions = np.random.default_rng(1).uniform(-1, 1, (9, 2, 2)).astype(np.float32)
    forms = (lambda x: x.astype(np.float64), lambda x: [list(map(float, row)) for row in x], lambda x: x)
    for t in range(9):
        got, want = b.step(forms[t % 3](actions[t])), a.step(actions[t])
        for x, y in zip(got[:4], want[:4], strict=True):
            assert np.array_equal(x, y), t
        _assert_same_infos(got[4], want[4], t)
    discrete = closing(make_vector_env("setup1", 2, 2, max_cycles=4))
    discrete.reset(seed=seed)
    with pytest.raises(InvalidActionError, match="must be one integer"):
        discrete.step(np.array([1.0, 2.0]))
    discrete.reset(seed=seed)
    as_list = discrete.step([7, 12])[0]
    discrete.reset(seed=seed)
    assert np.array_equal(discrete.step(np.array([7, 12], np.int32))[0], as_list)


def test_worker_vector_env_errors(closing):
    with pytest.raises(ConfigError, match="batch_size"):
        make_vector_env("setup1", 4, 2, options=VectorEnvOptions(batch_size=3))
    with pytest.raises(ConfigError, match="num_workers"):
        make_vector_env("setup1", 2, 3)
    with pytest.raises(ConfigError, match="render_mode"):
        make_vector_env("setup1", 2, render_mode="rgb_array")
    with pytest.raises(ConfigError, match="max_cycles"):  # the env's own checks, before any worker starts
        make_vector_env("setup1", 2, max_cycles=0)
    venv = closing(make_vector_env("setup1", 4, 2, max_cycles=5))
    with pytest.raises(EpisodeStateError, match="reset"):
        venv.step(np.zeros(4, np.int64))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="every env of a worker"):
        venv.send(np.zeros(1, np.int64), [0])
    with pytest.raises(InvalidActionError, match="outside Discrete") as raised:
        venv.step(np.array([0, 0, 0, 99]))
    assert "in worker 1" in "".join(getattr(raised.value, "__notes__", []))
    with pytest.raises(EpisodeStateError, match="reset"):  # a half-done step: the env must be reset
        venv.step(np.zeros(4, np.int64))
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (4, 64, 64, 3)
    venv.step(np.zeros(4, np.int64))
    venv.close()
    with pytest.raises(EpisodeStateError, match="closed"):
        venv.step(np.zeros(4, np.int64))


_UNGUARDED_SCRIPT = """
import numpy as np
import torch  # noqa: F401 - a training script's import, which the workers must not repeat
import pz_activetrack
envs = pz_activetrack.make_vector_env("setup1", 2, 2, max_cycles=5)
envs.reset(seed=0)
envs.step(np.zeros(2, np.int64))
print(sum("libtorch" in open(f"/proc/{pid}/maps").read() for pid in envs.worker_pids))
envs.close()
"""


def test_workers_do_not_import_the_scripts_main_module(tmp_path):
    """A script without an ``if __name__ == "__main__"`` guard works, and its imports
    (torch here) stay out of the workers."""
    script = tmp_path / "unguarded.py"
    script.write_text(_UNGUARDED_SCRIPT)
    root = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONPATH": str(root)})
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1] == "0"  # no worker mapped libtorch


@pytest.mark.skipif(not hasattr(os, "SCHED_BATCH"), reason="Linux only")
def test_workers_run_under_batch_scheduling_unless_told_not_to(closing):
    """Every thread of a worker, the renderer's included, is SCHED_BATCH by default (a woken
    worker does not preempt the parent), and keeps the default policy when asked."""
    def policies(options: VectorEnvOptions) -> dict[str, set[int]]:
        venv = closing(make_vector_env("setup1", 2, 2, max_cycles=5, options=options))
        venv.reset(seed=0)
        venv.step(np.zeros(2, np.int64))  # the renderer's threads exist by now
        found: dict[str, set[int]] = {}
        for pid in venv.worker_pids:
            for tid in os.listdir(f"/proc/{pid}/task"):
                name = "main" if int(tid) == pid else Path(f"/proc/{pid}/task/{tid}/comm").read_text().strip()
                found.setdefault(name, set()).add(os.sched_getscheduler(int(tid)))
        venv.close()
        assert len(venv.worker_pids) == 2 and len(found) >= 2  # the main thread and the renderer's
        return found

    batch = policies(VectorEnvOptions())
    assert set().union(*batch.values()) == {os.SCHED_BATCH}, batch
    default = policies(VectorEnvOptions(batch_scheduling=False))
    # Mesa runs its shader-cache thread at the lowest priority by itself; the others keep the default
    assert default.pop("main") == {os.SCHED_OTHER}
    assert {name: p for name, p in default.items() if "disk" not in name} == {"python": {os.SCHED_OTHER}}, default
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # the parent's own policy is left alone


def _helpers_of(pid: int) -> list[int]:
    """Child processes of ``pid`` named like pz_activetrack.rendering.awake's helpers."""
    children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    return [int(c) for c in children
            if Path(f"/proc/{c}/comm").exists() and Path(f"/proc/{c}/comm").read_text().strip() == "pz-awake"]


@pytest.mark.skipif(not hasattr(os, "memfd_create") or not hasattr(os, "SCHED_IDLE"), reason="Linux only")
def test_workers_keep_their_cores_awake_only_when_asked(closing, monkeypatch):
    """One helper per worker, on the worker's core, when asked by the option or by the
    environment variable; none by default or when told not to."""
    monkeypatch.delenv(awake.KEEP_AWAKE_ENV, raising=False)

    def helpers(options: VectorEnvOptions) -> tuple[bool, dict[int, list[int]]]:
        venv = closing(make_vector_env("setup1", 2, 2, max_cycles=5, options=options))
        venv.reset(seed=0)
        venv.step(np.zeros(2, np.int64))
        found = {pid: _helpers_of(pid) for pid in venv.worker_pids}
        for pid, (helper, *_) in ((p, h) for p, h in found.items() if h):
            assert os.sched_getaffinity(helper) == os.sched_getaffinity(pid)  # the worker's own core
            assert os.sched_getscheduler(helper) == os.SCHED_IDLE
        on = venv.keeps_cores_awake
        venv.close()
        return on, found

    on, found = helpers(VectorEnvOptions(keep_cores_awake=True))
    assert on and all(len(h) == 1 for h in found.values()), found
    on, found = helpers(VectorEnvOptions(keep_cores_awake=False))
    assert not on and not any(found.values()), found
    on, found = helpers(VectorEnvOptions())
    assert not on and not any(found.values()), found
    monkeypatch.setenv(awake.KEEP_AWAKE_ENV, "1")
    on, found = helpers(VectorEnvOptions())
    assert on and all(len(h) == 1 for h in found.values()), found
    on, found = helpers(VectorEnvOptions(keep_cores_awake=False))  # the option wins
    assert not on and not any(found.values()), found

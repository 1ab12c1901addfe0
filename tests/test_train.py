"""Training pipeline: network and parameter groups, reward normalisation, the SuperSuit
fixes, seeding, a smoke run with save/load, and resume."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecNormalize

from eval.runner import evaluate, evaluate_run
from experiments.seeds import SeedsConfig, run_name, ship_runs
from experiments.sweep import SweepConfig, choose, to_markdown, write_defaults
from pz_activetrack.config import ACTION_TYPES, REWARD_TYPES
from pz_activetrack.exceptions import ConfigError
from train.config import DEFAULTS_FILE, PAPER_GAMMA_GRID, TrainConfig, validated_defaults
from train.envs import make_vec_env
from train.network import PaperCNN, TrackerPolicy
from train.ppo import TrackerPPO, episode_advantages, minmax_normalize
from train.run import build_model, seed_everything, train

ROOT = Path(__file__).resolve().parents[1]
TINY = dict(n_steps=64, batch_size=32, n_epochs=2, checkpoint_every_steps=64)


@pytest.mark.fast
def test_minmax_normalisation_of_a_whole_episode_and_its_advantages():
    np.testing.assert_allclose(minmax_normalize(np.array([1.0, 3.0, 2.0, 10.0, 0.0])), [0.1, 0.3, 0.2, 1.0, 0.0])
    np.testing.assert_array_equal(minmax_normalize(np.array([5.0, 5.0, 5.0])), [0.0, 0.0, 0.0])  # constant -> 0
    # GAE by hand for 3 steps, gamma 0.5, lambda 1: A_t = sum_k gamma^k r_{t+k} - V_t, no value after the end
    rewards, values = np.array([1.0, 0.0, 2.0]), np.array([0.5, 0.25, 1.0])
    np.testing.assert_allclose(episode_advantages(rewards, values, 0.5, 1.0), [1.5 - 0.5, 1.0 - 0.25, 2.0 - 1.0])
    # lambda 0: one-step TD errors
    np.testing.assert_allclose(episode_advantages(rewards, values, 0.5, 0.0),
                               [1.0 + 0.5 * 0.25 - 0.5, 0.0 + 0.5 * 1.0 - 0.25, 2.0 - 1.0])


@pytest.mark.fast
def test_paper_normalisation_choice():
    assert TrainConfig(reward="td").minmax_rewards
    assert TrainConfig(reward="negative").minmax_rewards
    assert not TrainConfig(reward="hint").minmax_rewards  # [paper] bounded already
    assert not TrainConfig(reward="td", reward_normalization="vecnormalize").minmax_rewards
    with pytest.raises(ValueError, match="reward_normalization"):
        TrainConfig(reward_normalization="zscore")


@pytest.mark.fast
def test_network_shape_and_separate_actor_critic():
    obs_space = spaces.Box(0, 255, (3, 64, 64), np.uint8)
    cnn = PaperCNN(obs_space)
    assert cnn.features_dim == 512
    convs = [m for m in cnn.convs if isinstance(m, th.nn.Conv2d)]
    pools = [m for m in cnn.convs if isinstance(m, th.nn.AvgPool2d)]
    assert len(convs) == 3 and len(pools) == 3
    policy = TrackerPolicy(obs_space, spaces.Discrete(25), lambda _: 1e-4)
    assert policy.pi_features_extractor is not policy.vf_features_extractor
    linear = [m for m in policy.mlp_extractor.policy_net if isinstance(m, th.nn.Linear)]
    assert [m.out_features for m in linear] + [policy.action_net.out_features] == [256, 64, 25]
    box = TrackerPolicy(obs_space, spaces.Box(-1, 1, (2,), np.float32), lambda _: 1e-4)
    assert isinstance(box.action_net[-1], th.nn.Tanh)
    mean = box.action_net(th.randn(5, 64) * 100)
    assert mean.abs().max() <= 1.0


@pytest.mark.fast
def test_parameter_groups_have_their_own_learning_rates_and_survive_save_load(tmp_path, closing):
    cfg = TrainConfig(**TINY)
    venv = closing(make_vec_env(cfg.setup, cfg.env_kwargs(), seed=0))
    model = build_model(cfg, venv, None)
    groups = {g["name"]: g for g in model.policy.optimizer.param_groups}
    assert groups["actor"]["lr"] == 1e-4 and groups["critic"]["lr"] == 3e-4
    actor_ids = {id(p) for p in groups["actor"]["params"]}
    critic_ids = {id(p) for p in groups["critic"]["params"]}
    assert not actor_ids & critic_ids
    assert actor_ids | critic_ids == {id(p) for p in model.policy.parameters()}
    model._update_learning_rate(model.policy.optimizer)  # what SB3 calls before each update
    assert [g["lr"] for g in model.policy.optimizer.param_groups] == [1e-4, 3e-4]
    model.save(tmp_path / "m.zip")
    loaded = TrackerPPO.load(tmp_path / "m.zip", env=venv)
    loaded._update_learning_rate(loaded.policy.optimizer)
    assert {g["name"]: g["lr"] for g in loaded.policy.optimizer.param_groups} == {"actor": 1e-4, "critic": 3e-4}


def _play(venv, steps, action=12):
    obs = venv.reset()
    frames, dones_seen, infos_seen = [obs.copy()], [], []
    for _ in range(steps):
        obs, rewards, dones, infos = venv.step(np.full(venv.num_envs, action))
        frames.append(obs.copy())
        dones_seen.append(dones)
        infos_seen.append(infos)
    return np.array(frames), dones_seen, infos_seen


def test_env_copies_play_different_episodes_and_seed_reproduces_them(closing):
    a = closing(make_vec_env("setup1", {"action_type": "discrete"}, n_envs=2, seed=3))
    frames, _, _ = _play(a, 5)
    assert not np.array_equal(frames[:, 0], frames[:, 1])  # copies are not clones
    b = closing(make_vec_env("setup1", {"action_type": "discrete"}, n_envs=2, seed=3))
    frames_b, _, _ = _play(b, 5)
    np.testing.assert_array_equal(frames, frames_b)
    b.seed(4)  # SB3's VecEnv.seed stores the seed for the next reset instead of crashing
    frames_c, _, _ = _play(b, 1)
    assert not np.array_equal(frames_c[0], frames[0])


def test_dones_are_boolean_and_truncation_is_reported(closing):
    venv = closing(make_vec_env("setup1", {"action_type": "discrete", "max_cycles": 5, "lost_min_pixels": 0}, seed=0))
    _, dones, infos = _play(venv, 5)
    assert dones[-1].dtype == bool and dones[-1].all()
    assert infos[-1][0]["TimeLimit.truncated"] is True
    assert infos[-1][0]["terminal_observation"].shape == (64, 64, 3)
    assert not any(d.any() for d in dones[:-1])


def test_lost_target_is_a_termination_not_a_truncation(closing):
    venv = closing(make_vec_env("setup1", {"action_type": "discrete"}, seed=0))
    venv.reset()
    for _ in range(300):
        _, _, dones, infos = venv.step(np.array([4]))  # spin in place: the target leaves the view
        if dones[0]:
            break
    assert dones[0] and not infos[0].get("TimeLimit.truncated", False)


def test_vecnormalize_resets_returns_of_the_right_envs(closing):
    venv = closing(make_vec_env("setup1", {"action_type": "discrete", "max_cycles": 3, "lost_min_pixels": 0},
                        n_envs=3, n_cpus=0, seed=0))
    norm = VecNormalize(venv, norm_obs=False, norm_reward=True)
    norm.reset()
    norm.returns[:] = [1.0, 2.0, 3.0]
    for _ in range(3):
        norm.step(np.full(3, 12))
    # all three episodes were truncated at step 3, so every running return restarts at 0
    np.testing.assert_array_equal(norm.returns, np.zeros(3))


def test_truncation_bootstraps_from_the_terminal_value(monkeypatch, closing):
    cfg = TrainConfig(**TINY, reward="hint", gamma=0.99, protocol="rollout",
                      env_overrides={"max_cycles": 8, "lost_min_pixels": 0})
    venv = closing(make_vec_env(cfg.setup, cfg.env_kwargs(), seed=0))
    model = build_model(cfg, venv, None)
    model.policy.predict_values = lambda obs: th.full((obs.shape[0], 1), 10.0)  # a known critic
    model.learn(64)
    buffer = model.rollout_buffer
    truncated = [t for t in range(1, 64) if buffer.episode_starts[t, 0]]  # each episode is 8 steps
    assert truncated == list(range(8, 64, 8))
    rewards = buffer.rewards[:, 0]
    # a hint reward is the sum of two terms from {1, 0.5, -1.2} (not normalised); the last
    # step of each truncated episode also carries gamma * V(terminal) = 0.99 * 10
    sums = np.array(sorted({a + b for a in (1.0, 0.5, -1.2) for b in (1.0, 0.5, -1.2)}))
    last_steps = {s - 1 for s in truncated} | {63}
    for t in range(64):
        value = rewards[t] - (9.9 if t in last_steps else 0.0)
        assert np.abs(sums - value).min() < 1e-5, (t, rewards[t])


def test_seeding_gives_the_same_first_update(tmp_path, closing):
    def first_update():
        seed_everything(7)
        cfg = TrainConfig(**TINY, seed=7)
        venv = closing(make_vec_env(cfg.setup, cfg.env_kwargs(), seed=7))
        model = build_model(cfg, venv, None)
        model.learn(64)
        params = th.cat([p.detach().flatten() for p in model.policy.parameters()])
        venv.close()
        return params

    np.testing.assert_allclose(first_update().numpy(), first_update().numpy(), rtol=0, atol=1e-6)


def test_workers_backend_gives_the_supersuit_backends_first_update(closing):
    """The same seed gives the same episodes, so the same rollout and PPO update, whether
    SuperSuit steps the copies in this process or make_vector_env in worker processes
    (2 envs, 2 workers)."""
    def first_update(backend):
        seed_everything(7)
        cfg = TrainConfig(**TINY, seed=7, n_envs=2, n_cpus=2 if backend == "workers" else 1, vec_backend=backend,
                          protocol="rollout", env_overrides={"max_cycles": 20})
        venv = closing(make_vec_env(cfg.setup, cfg.env_kwargs(), cfg.n_envs, cfg.n_cpus, seed=7, backend=backend))
        model = build_model(cfg, venv, None)
        model.learn(128)
        venv.close()
        return th.cat([p.detach().flatten() for p in model.policy.parameters()]), model.rollout_buffer

    supersuit, supersuit_buffer = first_update("supersuit")
    workers, worker_buffer = first_update("workers")
    np.testing.assert_array_equal(supersuit_buffer.observations, worker_buffer.observations)
    np.testing.assert_array_equal(supersuit_buffer.rewards, worker_buffer.rewards)
    assert supersuit_buffer.episode_starts.sum() >= 6  # episodes of 20 steps ended and restarted in both envs
    np.testing.assert_allclose(supersuit.numpy(), workers.numpy(), rtol=0, atol=1e-6)


def test_smoke_train_save_reload_act_and_resume(tmp_path):
    cfg = TrainConfig(**TINY, episodes=10_000, timesteps=128, action_type="continuous")
    out = tmp_path / "run"
    model_path = train(cfg, out, progress=False)
    for name in ("model.zip", "config.json", "episodes.csv", "checkpoints/last.zip", "checkpoints/last.json"):
        assert (out / name).exists(), name
    saved = json.loads((out / "config.json").read_text())
    assert saved["train"]["actor_lr"] == 1e-4 and saved["env"]["action_type"] == "continuous"
    assert saved["versions"]["sapien"].startswith("3.") and saved["git_commit"]
    model = TrackerPPO.load(model_path)
    action, _ = model.predict(np.zeros((64, 64, 3), np.uint8), deterministic=True)
    assert action.shape == (2,) and np.abs(action).max() <= 1.0
    with pytest.raises(FileExistsError, match="--resume"):
        train(cfg, out, progress=False)
    # resume continues from the checkpoint (128 steps) to a larger budget, same config
    train(TrainConfig(), out, resume=True, progress=False, budget={"timesteps": 256})
    assert json.loads((out / "checkpoints" / "last.json").read_text())["timesteps"] >= 256
    resumed = json.loads((out / "config.json").read_text())
    assert resumed["train"]["action_type"] == "continuous" and resumed["train"]["timesteps"] == 256


@pytest.mark.fast
def test_sweep_chooses_most_steps_then_least_error():
    results = [
        {"action_type": "discrete", "reward": "td", "gamma": g, "steps_per_episode": s, "distance_error_m": e,
         "run": f"r{g}"}
        for g, s, e in [(0.01, 500, 0.02), (0.5, 800, 0.05), (0.99, 800, 0.03)]
    ]
    chosen = choose(results)
    assert chosen["discrete/td"]["gamma"] == 0.99
    table = to_markdown(results, chosen, "15000 env steps")
    assert "| discrete | td | 500 / 0.020 | - | 800 / 0.050 | - | 800 / 0.030 | 0.99 |" in table


@pytest.mark.fast
def test_the_default_gammas_are_the_shipped_sweeps_choice():
    defaults = validated_defaults()
    sweep = json.loads((ROOT / defaults["sweep"]).read_text())
    assert defaults["gammas"] == {key: pick["gamma"] for key, pick in sweep["chosen"].items()}
    assert defaults["protocol"] == TrainConfig().protocol
    resolved = TrainConfig(action_type="continuous", reward="hint").resolved()
    assert resolved.gamma == defaults["gammas"]["continuous/hint"]


@pytest.mark.fast
def test_sweep_writes_the_chosen_gammas_into_the_training_defaults(tmp_path):
    path = tmp_path / "defaults.json"
    path.write_text(DEFAULTS_FILE.read_text())
    before = json.loads(path.read_text())
    chosen = {f"{a}/{r}": {"gamma": g} for (a, r), g in zip(itertools.product(ACTION_TYPES, REWARD_TYPES),
                                                            (PAPER_GAMMA_GRID + PAPER_GAMMA_GRID)[:6], strict=True)}
    written = write_defaults(chosen, Path("runs/x/results.json"), path)
    assert json.loads(path.read_text()) == written
    assert written["gammas"]["discrete/negative"] == 0.01 and written["gammas"]["continuous/negative"] == 0.75
    assert written["budget_timesteps"] == before["budget_timesteps"] and written["sweep"] == "runs/x/results.json"
    del chosen["continuous/td"]
    with pytest.raises(ConfigError, match="continuous/td"):
        write_defaults(chosen, Path("runs/x/results.json"), path)
    assert json.loads(path.read_text()) == written  # nothing lost
    with pytest.raises(ConfigError, match="--merge"):
        SweepConfig(merge=(tmp_path / "missing.json",))


def test_evaluate_reports_the_papers_metrics(tmp_path):
    cfg = TrainConfig(**TINY, timesteps=64, env_overrides={"max_cycles": 50})
    train(cfg, tmp_path / "run", progress=False)
    result = evaluate_run(tmp_path / "run", episodes=3)
    episodes = evaluate(str(tmp_path / "run"), "setup1", episodes=3)["per_episode"]
    assert result["steps_per_episode"] == pytest.approx(np.mean([e["steps"] for e in episodes]))
    # the episode length is the task's (the setup's 1000 steps), not the 50 the run trained with
    assert [e["lost"] for e in episodes] == [e["steps"] < 1000 for e in episodes]
    assert result["lost_rate"] == pytest.approx(np.mean([e["steps"] < 1000 for e in episodes]))
    # the target starts 0.2 +- 0.02 m away and is lost beyond ~1.3 m
    assert all(0 < e["distance_error_m"] < 1.2 for e in episodes)
    assert result["episodes"] == 3 and result["setup"] == "setup1" and "steps_per_episode_ci95" in result
    again = evaluate_run(tmp_path / "run", episodes=3)
    assert again == result  # fixed seeds, deterministic actions


def test_resume_after_a_hard_kill_continues_from_the_last_checkpoint(tmp_path):
    """kill -9 in the middle of a run: the checkpoint and its counters survive, the
    episode log is cut back to them, and --resume finishes the budget."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "train", "--timesteps", "100000", "--n-steps", "64", "--checkpoint-every", "64",
           "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 240
    while time.time() < deadline and not (out / "checkpoints" / "last.json").exists():
        time.sleep(0.5)
    time.sleep(3)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    counters = json.loads((out / "checkpoints" / "last.json").read_text())
    assert counters["timesteps"] >= 64
    TrackerPPO.load(out / "checkpoints" / "last.zip")  # the checkpoint is whole (atomic write)
    done = subprocess.run(cmd[:-1] + ["--resume", "--timesteps", str(counters["timesteps"] + 128)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    final = json.loads((out / "checkpoints" / "last.json").read_text())
    assert final["timesteps"] >= counters["timesteps"] + 128
    assert (out / "model.zip").exists()


def test_shipped_copy_without_optimizer_loads_and_acts_the_same(tmp_path):
    import zipfile

    from experiments.ship import copy_without_optimizer

    cfg = TrainConfig(**TINY, timesteps=64)
    train(cfg, tmp_path / "run", progress=False)
    src, dst = tmp_path / "run" / "model.zip", tmp_path / "shipped.zip"
    copy_without_optimizer(src, dst)
    assert zipfile.ZipFile(dst).getinfo("policy.optimizer.pth").file_size < 0.1 * zipfile.ZipFile(
        src).getinfo("policy.optimizer.pth").file_size
    assert dst.stat().st_size < 0.6 * src.stat().st_size
    obs = np.random.default_rng(0).integers(0, 255, (64, 64, 3), dtype=np.uint8)
    a = TrackerPPO.load(src).predict(obs, deterministic=True)[0]
    b = TrackerPPO.load(dst).predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(a, b)


def test_seeds_ship_to_copies_finished_runs_only(tmp_path):
    out, trackers = tmp_path / "seeds", tmp_path / "trackers"
    cfg = TrainConfig(**TINY, timesteps=64)
    train(cfg, out / run_name(cfg.action_type, cfg.reward, 0), progress=False)
    c = SeedsConfig(out=out, seeds=(0, 1), action_types=(cfg.action_type,), rewards=(cfg.reward,))
    copies = ship_runs(c, trackers)
    assert [p.name for p in copies] == [run_name(cfg.action_type, cfg.reward, 0)]  # seed 1 never trained
    assert sorted(p.name for p in trackers.iterdir()) == [copies[0].name]
    assert {"model.zip", "config.json", "episodes.csv"} <= {p.name for p in copies[0].iterdir()}
    obs = np.random.default_rng(0).integers(0, 255, (64, 64, 3), dtype=np.uint8)
    src = out / copies[0].name / "model.zip"
    np.testing.assert_array_equal(TrackerPPO.load(src).predict(obs, deterministic=True)[0],
                                  TrackerPPO.load(copies[0] / "model.zip").predict(obs, deterministic=True)[0])


@pytest.mark.fast
def test_seeds_train_with_the_gammas_of_a_defaults_file(tmp_path):
    shipped = ROOT / "results" / "tables_seeds" / "defaults.json"
    c = SeedsConfig(gammas_from=shipped)
    saved = json.loads((ROOT / "trackers" / "seeds" / "setup1_discrete_td_seed1" / "config.json").read_text())
    assert c.gammas()["discrete/td"] == saved["train"]["gamma"]  # the committed seed tables' runs
    assert SeedsConfig().gammas() == {}  # today's defaults
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps({"gammas": {"discrete/td": 0.5}}))
    with pytest.raises(ConfigError, match="no gamma for discrete/negative"):
        SeedsConfig(gammas_from=partial)
    SeedsConfig(gammas_from=partial, action_types=("discrete",), rewards=("td",))
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ConfigError, match="train/defaults.json"):
        SeedsConfig(gammas_from=tmp_path / "bad.json")


def test_multiprocess_vec_env_after_sapien_init_is_a_clear_error(closing):
    import pz_activetrack

    env = closing(pz_activetrack.parallel_env())
    env.reset(seed=0)  # the renderer now exists in this process
    with pytest.raises(RuntimeError, match="fork"):
        make_vec_env("setup1", {"action_type": "discrete"}, n_envs=2, n_cpus=2)


def test_bfloat16_cnns_are_close_to_float32_and_not_saved(tmp_path, monkeypatch, closing):
    from train import network

    obs_space = spaces.Box(0, 255, (3, 64, 64), np.uint8)
    policy = TrackerPolicy(obs_space, spaces.Discrete(25), lambda _: 1e-4)
    x = th.rand(8, 3, 64, 64)
    with th.no_grad():
        exact = policy.pi_features_extractor(x)
        network.use_bfloat16(policy)
        assert policy.pi_features_extractor.bfloat16 and policy.vf_features_extractor.bfloat16
        approx = policy.pi_features_extractor(x)
        assert approx.dtype == th.float32 and not th.equal(approx, exact)
        # bfloat16 keeps 8 significant bits: features agree to ~1 % of their scale
        assert (approx - exact).abs().max() <= 0.02 * exact.abs().max()
        network.use_bfloat16(policy, on=False)
        assert th.equal(policy.pi_features_extractor(x), exact)

    with pytest.raises(ValueError, match="cnn_precision"):
        TrainConfig(cnn_precision="float16")
    cfg = TrainConfig(**TINY, timesteps=64, cnn_precision="bfloat16")
    model_path = train(cfg, tmp_path / "run", progress=False)
    loaded = TrackerPPO.load(model_path)  # a loaded model computes in float32 (eval)
    assert not loaded.policy.pi_features_extractor.bfloat16
    action, _ = loaded.predict(np.zeros((64, 64, 3), np.uint8), deterministic=True)
    assert 0 <= int(action) < loaded.action_space.n
    # "auto" follows the hardware check
    monkeypatch.setattr(network, "bfloat16_is_fast", lambda device: False)
    monkeypatch.setattr("train.run.bfloat16_is_fast", lambda device: False)
    venv = closing(make_vec_env("setup1", {"action_type": "discrete"}, 1, 1, seed=0))
    auto = build_model(TrainConfig(**TINY, cnn_precision="auto"), venv, None)
    assert not auto.policy.pi_features_extractor.bfloat16
    venv.close()


_PIN_PROBE = """
import json, os, sys
import numpy as np
from train.envs import make_vec_env
result = {"cores": sorted(os.sched_getaffinity(0))}
for pin in (True, False):
    venv = make_vec_env("setup1", {"action_type": "discrete", "max_cycles": 5}, n_envs=2, n_cpus=2, seed=0,
                        pin_workers=pin)
    venv.reset()
    venv.step(np.zeros(2, dtype=np.int64))
    result[str(pin)] = [[sorted(os.sched_getaffinity(int(t))) for t in os.listdir(f"/proc/{pid}/task")]
                        for pid in venv.venv.worker_pids]
    venv.close()
print(json.dumps(result))
"""


@pytest.mark.skipif(not hasattr(__import__("os"), "sched_setaffinity"), reason="Linux only")
def test_supersuit_workers_are_pinned_to_their_own_cores():
    # in a fresh process: SuperSuit forks, and this process may already have a renderer
    import subprocess
    import sys
    from pathlib import Path

    done = subprocess.run([sys.executable, "-c", _PIN_PROBE], capture_output=True, text=True, timeout=300,
                          cwd=Path(__file__).resolve().parents[1])
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    cores = result["cores"]
    for i, threads in enumerate(result["True"]):
        assert len(threads) >= 2  # the env's thread and the renderer's
        assert all(t == [cores[i % len(cores)]] for t in threads)
    assert all(threads[0] == cores for threads in result["False"])

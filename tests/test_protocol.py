"""The paper's training protocol: updates on whole episodes, exactly 10 gradient steps per
episode, the squashed Gaussian, the training log per episode, and evaluation in the env a
tracker was trained in."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from torch.distributions import Normal, TanhTransform, TransformedDistribution

from eval.runner import EpisodeRunner, tracker_env_kwargs
from pz_activetrack.exceptions import ConfigError
from train.config import VEC_BACKENDS, TrainConfig
from train.envs import make_vec_env
from train.network import TanhGaussianDistribution, TrackerPolicy
from train.ppo import Episode, EpisodeBuffer
from train.run import build_model, train

TINY = dict(n_steps=64, batch_size=32, n_epochs=2, checkpoint_every_steps=10_000, torch_threads=1)


def _rows(path):
    with open(path) as handle:
        return list(csv.DictReader(handle))


@pytest.mark.parametrize("protocol", ["paper", "rollout"])
def test_every_episode_is_normalised_and_updated_whole(tmp_path, protocol):
    """updates.csv names the episode of every sample of every update: each finished
    episode appears in exactly one update with all its steps (episodes.csv lengths)."""
    cfg = TrainConfig(**TINY, protocol=protocol, timesteps=400, gamma=0.5, env_overrides={"max_cycles": 60})
    train(cfg, tmp_path / "run", progress=False)
    lengths = [int(r["length"]) for r in _rows(tmp_path / "run" / "episodes.csv")]
    updates = _rows(tmp_path / "run" / "updates.csv")
    ids = [int(r["episode_id"]) for r in updates]
    assert len(ids) == len(set(ids)), "an episode was split over two updates"
    assert ids == sorted(ids) and ids[0] == 0 and len(lengths) >= 7
    assert [int(r["samples"]) for r in updates] == lengths[: len(ids)]
    if protocol == "paper":  # one update per episode, right after it
        assert len({r["timesteps"] for r in updates}) == len(updates) == len(lengths)
    else:  # at least n_steps samples per update
        per_update = {}
        for r in updates:
            per_update[r["timesteps"]] = per_update.get(r["timesteps"], 0) + int(r["samples"])
        assert all(n >= 64 for n in per_update.values())


def test_two_envs_never_split_an_episode(tmp_path):
    cfg = TrainConfig(**TINY, protocol="rollout", n_envs=2, timesteps=400, gamma=0.5,
                      env_overrides={"max_cycles": 50})
    train(cfg, tmp_path / "run", progress=False)
    updates = _rows(tmp_path / "run" / "updates.csv")
    ids = [int(r["episode_id"]) for r in updates]
    assert len(ids) == len(set(ids)) and all(1 <= int(r["samples"]) <= 50 for r in updates)
    assert sorted(int(r["length"]) for r in _rows(tmp_path / "run" / "episodes.csv")) == sorted(
        int(r["samples"]) for r in updates)


def test_paper_protocol_does_exactly_10_gradient_steps_per_episode(closing):
    cfg = TrainConfig(protocol="paper", gamma=0.5, timesteps=200, torch_threads=1, env_overrides={"max_cycles": 80})
    assert (cfg.n_epochs, cfg.batch_size) == (10, 64)  # [paper]
    model = build_model(cfg, closing(make_vec_env("setup1", cfg.env_kwargs(), seed=0)), None)
    steps, batches, step = [], [], model.policy.optimizer.step

    def counted_step(*args, **kwargs):
        steps[-1] += 1
        return step(*args, **kwargs)

    model.policy.optimizer.step = counted_step
    sizes = []
    model.update_log = lambda ids: (steps.append(0), sizes.append(len(ids)))
    get = EpisodeBuffer.get

    def recorded_get(self, batch_size=None):
        for batch in get(self, batch_size):
            batches.append(len(batch.actions))
            yield batch

    EpisodeBuffer.get = recorded_get
    try:
        model.learn(200)
    finally:
        EpisodeBuffer.get = get
    assert len(steps) >= 3 and steps == [10] * len(steps)
    assert batches == [min(64, n) for n in sizes for _ in range(10)]


@pytest.mark.fast
def test_a_short_episode_is_used_whole_in_each_gradient_step():
    space = spaces.Box(0, 1, (1,), np.float32)
    episode = Episode(3, observations=[np.array([i], np.float32) for i in range(20)],
                      actions=[np.array([0.0], np.float32)] * 20, rewards=list(range(20)), values=[0.0] * 20,
                      log_probs=[0.0] * 20)
    episode.advantages, episode.returns = np.zeros(20, np.float32), np.zeros(20, np.float32)
    buffer = EpisodeBuffer([episode], space, space, "cpu", 0.9, 0.95, gradient_steps=10)
    batches = list(buffer.get(64))
    assert len(batches) == 10
    assert all(sorted(b.observations[:, 0].tolist()) == list(range(20)) for b in batches)
    assert set(buffer.episode_ids) == {3}


@pytest.mark.fast
def test_squashed_gaussian_log_probability_is_that_of_tanh_of_the_sample():
    mean, log_std = th.tensor([[0.3, -1.2]]), th.tensor([0.1, -0.4])
    dist = TanhGaussianDistribution(2).proba_distribution(mean, log_std)
    u = th.tensor([[0.5, -2.0]])
    reference = TransformedDistribution(Normal(mean, log_std.exp()), [TanhTransform()])
    expected = reference.log_prob(th.tanh(u)).sum(-1)
    assert th.allclose(dist.log_prob(u), expected, atol=1e-4)
    assert dist.entropy() is None


@pytest.mark.fast
def test_continuous_tracker_acts_through_tanh_in_training_and_evaluation():
    box = spaces.Box(-1.0, 1.0, (2,), np.float32)
    image = spaces.Box(0, 255, (3, 64, 64), np.uint8)
    policy = TrackerPolicy(image, box, lambda _: 1e-4, squash="sample")
    obs = th.zeros(1, 3, 64, 64)
    with th.no_grad():
        u, _, _ = policy(obs)
        mean = policy.get_distribution(obs).distribution.mean
        deterministic = policy._predict(obs, deterministic=True)
    np.testing.assert_allclose(policy.env_actions(u.numpy()), np.tanh(u.numpy()))  # no clipping
    assert th.allclose(deterministic, th.tanh(mean))
    legacy = TrackerPolicy(image, box, lambda _: 1e-4)  # squash="mean": models saved before the option
    assert isinstance(legacy.action_net, th.nn.Sequential) and not legacy.squashes_samples


def test_every_backend_logs_the_same_episodes(tmp_path):
    """Every backend logs each finished episode with its own last errors (SuperSuit merges
    the next episode's reset info over the last step's, which train.envs keeps aside)."""
    rows = {}
    for backend in VEC_BACKENDS:
        cfg = TrainConfig(**TINY, vec_backend=backend, timesteps=300, gamma=0.5, env_overrides={"max_cycles": 40})
        train(cfg, tmp_path / backend, progress=False)
        rows[backend] = _rows(tmp_path / backend / "episodes.csv")
    assert len(rows["supersuit"]) >= 5 and rows["supersuit"] == rows["workers"]


def test_evaluation_rebuilds_the_env_the_tracker_was_trained_in(tmp_path):
    cfg = TrainConfig(**TINY, timesteps=64, gamma=0.5,
                      env_overrides={"max_cycles": 30, "camera": {"fov_x_rad": 0.9}, "lost_min_pixels": 5})
    train(cfg, tmp_path / "run", progress=False)
    runner = EpisodeRunner(str(tmp_path / "run"), "obstacles")
    try:
        config = runner.env.unwrapped.config
        # the tracker's own settings come from its config.json, the task's from the setup
        assert (config.camera.fov_x_rad, config.lost_min_pixels) == (0.9, 5)
        assert config.world.obstacle_field is not None and config.max_cycles == 1000
    finally:
        runner.close()
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    saved["env"]["camera"]["lens_distortion"] = 0.1  # a field this version does not know
    (tmp_path / "run" / "config.json").write_text(json.dumps(saved))
    with pytest.raises(ConfigError, match="cannot be honoured.*lens_distortion"):
        tracker_env_kwargs(str(tmp_path / "run"))


@pytest.mark.fast
def test_configs_saved_before_the_protocol_field_replay_as_trained():
    saved = TrainConfig().to_dict()
    del saved["protocol"]
    assert TrainConfig.from_dict(saved).protocol == "rollout"
    resolved = TrainConfig(action_type="continuous", reward="hint").resolved()
    assert resolved.gamma is not None and resolved.timesteps is not None


def test_a_tracker_saved_with_tanh_on_the_mean_starts_a_squashed_gaussian_run_acting_the_same(closing):
    from train.ppo import TrackerPPO
    from train.run import _load_weights

    cfg = TrainConfig(action_type="continuous", reward="hint", gamma=0.75, torch_threads=1)
    model = build_model(cfg, closing(make_vec_env("setup1", cfg.env_kwargs(), seed=0)), None)
    _load_weights(model, "trackers/setup1_continuous_hint/model.zip")
    saved = TrackerPPO.load("trackers/setup1_continuous_hint/model.zip", device="cpu")
    assert (saved.policy.squash, model.policy.squash) == ("mean", "sample")
    obs = np.random.default_rng(0).integers(0, 255, (8, 64, 64, 3), dtype=np.uint8)
    np.testing.assert_allclose(model.predict(obs, deterministic=True)[0], saved.predict(obs, deterministic=True)[0],
                               atol=1e-6)

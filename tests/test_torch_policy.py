"""Torch exports (pz_activetrack.policies.torch_policy): what python -m train.rllib writes and python -m
eval loads without Ray, as trackers and as targets."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from gymnasium import spaces

from eval.runner import evaluate, make_tracker, tracker_env_kwargs, training_setup
from experiments.ship import ship_run
from pz_activetrack.config import EnvConfig
from pz_activetrack.envs import setups
from pz_activetrack.exceptions import CheckpointError
from pz_activetrack.policies.export_files import is_torch_export
from pz_activetrack.policies.targets import make_target, target_env_kwargs, target_label
from pz_activetrack.policies.torch_policy import (
    FORMAT,
    ActorCritic,
    NetworkSpec,
    TorchPolicy,
    load_network,
    network_from_sb3_model,
    read_config,
    save_export,
)
from pz_activetrack.tools import home
from pz_activetrack.tools.runs import model_path

ROOT = Path(__file__).resolve().parents[1]

IMAGE = spaces.Box(0.0, 1.0, (3, 64, 64), np.float32)
TARGET_OBS = spaces.Box(-15.0, 15.0, (15,), np.float32)
CNN = {"encoder": "paper_cnn", "hidden": (256, 64), "activation": "relu"}
MLP = {"encoder": "none", "hidden": (64, 64), "activation": "tanh"}
ENV = {"action_type": "discrete", "image_layout": "chw", "image_dtype": "float32"}


def export(folder, role: str, action_space, seed: int = 0):
    torch.manual_seed(seed)
    obs_space, layers = (IMAGE, CNN) if role == "tracker" else (TARGET_OBS, MLP)
    network = ActorCritic(NetworkSpec.for_spaces(obs_space, action_space, **layers))
    config = {"role": role, "setup": "setup2", "env": EnvConfig.from_kwargs(**ENV).to_dict(),
              "train": {"setup": "setup2", "frame_stack": 1}}
    if role == "target":
        config["target_env"] = {"target_max_wheel_fraction": 0.6}
    return save_export(folder, network, config), network


@pytest.mark.fast
def test_networks_are_the_papers_with_separate_actor_and_critic():
    network = ActorCritic(NetworkSpec.for_spaces(IMAGE, spaces.Discrete(25), **CNN))
    convs = network.actor[0]
    assert [m.kernel_size for m in convs if isinstance(m, torch.nn.Conv2d)] == [(5, 5), (3, 3), (3, 3)]
    assert sum(isinstance(m, torch.nn.AvgPool2d) for m in convs) == 3
    assert [m.out_features for m in network.actor if isinstance(m, torch.nn.Linear)] == [256, 64, 25]
    assert [m.out_features for m in network.critic if isinstance(m, torch.nn.Linear)] == [256, 64, 1]
    assert not set(map(id, network.actor.parameters())) & set(map(id, network.critic.parameters()))
    x = torch.rand(4, 3, 64, 64)
    assert network(x).shape == (4, 25) and network.value(x).shape == (4,)
    box = ActorCritic(NetworkSpec.for_spaces(TARGET_OBS, spaces.Box(-0.6, 0.6, (2,), np.float32), **MLP))
    assert box(torch.rand(4, 15)).shape == (4, 4)  # mean and log-std of a diagonal Gaussian


@pytest.mark.fast
def test_box_actions_are_the_clipped_mean_scaled_to_the_box():
    spec = NetworkSpec.for_spaces(TARGET_OBS, spaces.Box(-0.6, 0.6, (2,), np.float32), **MLP)
    network = ActorCritic(spec)
    last = network.actor[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(torch.tensor([2.0, -0.5, 0.0, 0.0]))  # means 2 (clipped to 1) and -0.5; log-stds
    np.testing.assert_allclose(network.deterministic_action(torch.zeros(1, 15)).numpy(), [[0.6, -0.3]], atol=1e-6)


@pytest.mark.fast
def test_an_export_loads_into_the_same_network(tmp_path):
    folder, network = export(tmp_path / "run_tracker", "tracker", spaces.Discrete(25))
    assert is_torch_export(folder) and is_torch_export(folder / "policy.pt") and not is_torch_export(tmp_path)
    assert read_config(folder)["format"] == FORMAT
    loaded = load_network(folder / "policy.pt")
    x = torch.rand(3, 3, 64, 64)
    torch.testing.assert_close(loaded(x), network(x))
    torch.testing.assert_close(loaded.value(x), network.value(x))
    policy = TorchPolicy(folder)
    action = policy.act(np.random.default_rng(0).random((3, 64, 64), dtype=np.float32))
    assert isinstance(action, int) and 0 <= action < 25


@pytest.mark.fast
def test_exports_are_refused_when_their_config_or_weights_do_not_fit(tmp_path):
    folder, _ = export(tmp_path / "a", "tracker", spaces.Discrete(25))
    config = json.loads((folder / "config.json").read_text())
    (folder / "config.json").write_text(json.dumps({**config, "format": "something-else"}))
    with pytest.raises(CheckpointError, match="format"):
        load_network(folder)
    other, _ = export(tmp_path / "b", "tracker", spaces.Discrete(9))  # 9 logits, not 25
    (folder / "config.json").write_text(json.dumps(config))
    (folder / "policy.pt").write_bytes((other / "policy.pt").read_bytes())
    with pytest.raises(CheckpointError, match="weights"):
        load_network(folder)


@pytest.mark.fast
def test_eval_finds_exports_as_trackers_and_targets(tmp_path):
    tracker, _ = export(tmp_path / "sp_tracker", "tracker", spaces.Discrete(25))
    target, _ = export(tmp_path / "sp_target", "target", spaces.Box(-0.6, 0.6, (2,), np.float32))
    assert model_path(tracker) == tracker / "policy.pt"
    kwargs, frame_stack = tracker_env_kwargs(str(tracker))
    assert (kwargs["image_layout"], kwargs["image_dtype"], kwargs["action_type"], frame_stack) == \
        ("chw", "float32", "discrete", 1)
    assert training_setup(str(tracker)) == "setup2"
    policy = make_target(str(target))
    assert isinstance(policy, TorchPolicy)
    action = policy.act(np.zeros(15, np.float32))
    assert action.dtype == np.float32 and action.shape == (2,) and np.all(np.abs(action) <= 0.6)
    assert target_env_kwargs(str(target)) == {"target_max_wheel_fraction": 0.6}
    assert target_label(str(target)) == "sp_target" and target_label(str(target / "policy.pt")) == "sp_target"
    env = setups.make_env("setup1", **kwargs)
    assert isinstance(make_tracker(str(tracker), env), TorchPolicy)
    env.close()


def test_an_exported_pair_plays_an_evaluation(tmp_path):
    tracker, _ = export(tmp_path / "sp_tracker", "tracker", spaces.Discrete(25))
    target, _ = export(tmp_path / "sp_target", "target", spaces.Box(-0.6, 0.6, (2,), np.float32))
    result = evaluate(str(tracker), "setup1", episodes=2, env_overrides={"max_cycles": 15}, target=str(target))
    assert result["target"] == "sp_target" and len(result["per_episode"]) == 2
    assert all(1 <= e["steps"] <= 15 for e in result["per_episode"])


@pytest.mark.fast
def test_a_discrete_sb3_tracker_converts_to_the_same_logits_and_values(tmp_path):
    from stable_baselines3 import PPO  # the train extra

    folder = ROOT / "trackers" / "crowd_discrete_td"
    model = PPO.load(folder / "model.zip", device="cpu")
    spec = NetworkSpec.for_spaces(IMAGE, spaces.Discrete(25), **CNN)
    network = network_from_sb3_model(folder, spec)  # the run folder, or its model.zip
    assert network_from_sb3_model(folder / "model.zip", spec).state_dict().keys() == network.state_dict().keys()
    images = np.random.default_rng(0).integers(0, 256, (6, 3, 64, 64), dtype=np.uint8)
    obs, _ = model.policy.obs_to_tensor(images)
    with torch.no_grad():
        logits = model.policy.get_distribution(obs).distribution.logits
        values = model.policy.predict_values(obs).squeeze(-1)
        ours = torch.as_tensor(images, dtype=torch.float32) / 255.0  # the env's float32 CHW image
        assert torch.allclose(torch.log_softmax(network(ours), -1), logits, atol=1e-5)
        assert torch.allclose(network.value(ours), values, atol=1e-5)
    with pytest.raises(CheckpointError, match="only a discrete tracker"):
        network_from_sb3_model(folder, NetworkSpec.for_spaces(IMAGE, spaces.Box(-1, 1, (2,), np.float32), **CNN))
    with pytest.raises(CheckpointError, match="not the paper's network"):
        network_from_sb3_model(folder, NetworkSpec.for_spaces(IMAGE, spaces.Discrete(9), **CNN))
    (tmp_path / "model.zip").write_bytes(b"not a zip")
    with pytest.raises(CheckpointError, match="not a readable model.zip"):
        network_from_sb3_model(tmp_path / "model.zip", spec)


def test_an_export_ships_as_a_tracker_and_is_listed(tmp_path):
    torch.manual_seed(0)
    network = ActorCritic(NetworkSpec.for_spaces(IMAGE, spaces.Discrete(25), **CNN))
    config = {"role": "tracker", "setup": "setup1", "env": EnvConfig.from_kwargs(**ENV).to_dict(), "env_steps": 4000,
              "train": {"setup": "setup1", "frame_stack": 1, "action_type": "discrete", "reward": "td", "gamma": 0.95}}
    run = save_export(tmp_path / "run" / "export" / "run_tracker", network, config)
    trackers = tmp_path / "trackers"
    shipped = ship_run(run, "mine", episodes=2, trackers=trackers)
    assert sorted(p.name for p in shipped.iterdir()) == ["config.json", "eval.json", "policy.pt"]
    assert home.shipped(trackers) == ["mine"]
    for key, value in network.state_dict().items():
        assert torch.equal(load_network(shipped).state_dict()[key], value)
    assert json.loads((shipped / "eval.json").read_text())["episodes"] == 2
    assert "| mine | discrete | td | 0.95 | 4000 |" in (trackers / "README.md").read_text()
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "policy.pt").write_bytes(b"no")
    (tmp_path / "broken" / "config.json").write_text("{}")
    with pytest.raises(CheckpointError):
        ship_run(tmp_path / "broken", "broken", episodes=1, trackers=trackers)
    assert home.shipped(trackers) == ["mine"]

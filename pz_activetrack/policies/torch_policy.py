"""Policies saved as a plain torch ``state_dict`` with a JSON spec, for trackers and
targets trained outside Stable-Baselines3 (``python -m train.rllib`` writes them).

An export is a folder::

    policy.pt     torch.save(ActorCritic.state_dict()): actor and critic, float32 tensors
    config.json   {"format": FORMAT, "role": "tracker" | "target", "network": NetworkSpec,
                   "env": EnvConfig.to_dict(), "train": {...}, "setup": ..., "target_env": {...}}

Loading needs torch and nothing of the library that trained it (no Ray): the layers are
defined here, once, and the trainer wraps this very :class:`ActorCritic`, so the keys of
its ``state_dict`` are the trainer's. ``eval`` finds an export by its ``policy.pt``
(:func:`pz_activetrack.policies.export_files.is_torch_export`); as a tracker it runs in the env
config saved with it, as a target with its ``target_env`` (e.g. its wheel-speed limit), like
an SB3 run folder.

Networks (separate actor and critic, as the paper's, see ``train/network.py``):

* ``encoder="paper_cnn"``: the tracker's image, channels first, float32 in [0, 1]
  (``image_layout="chw"``, ``image_dtype="float32"``): conv 5x5/2 16 -> conv 3x3 32 ->
  conv 3x3 32, each ReLU + 2x2 average pooling, then fc ``hidden`` (256, 64) with ReLU;
* ``encoder="none"``: an MLP on a vector (the target's 15 floats), fc ``hidden`` (64, 64)
  with ``activation`` (tanh).

The actor's output is RLlib's action-distribution input: ``n`` logits (Categorical) for
a ``Discrete(n)`` space; for a ``Box``, the mean and log-std of a diagonal Gaussian
concatenated, whose deterministic action is the mean, clipped to [-1, 1] and scaled to
the box (RLlib's ``normalize_actions``: the network acts in [-1, 1]).

A discrete tracker trained by ``python -m train`` (an SB3 ``model.zip`` of the same
network) converts to an :class:`ActorCritic` without SB3 (:func:`network_from_sb3_model`),
so that ``python -m train.rllib --init-tracker`` starts from its weights.

This module imports torch at the top: it is an optional part of the package (torch is
the ``train`` extra), imported by :mod:`pz_activetrack.policies.targets` only when a target spec
names an export.
"""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from ..exceptions import CheckpointError
from .export_files import TORCH_EXPORT_FILE as WEIGHTS
from .portable_inference import ACTION_DTYPE, COMPUTE_DTYPE

FORMAT = "pz-activetrack/torch-policy-v1"
CONFIG = "config.json"
ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh}


def paper_convs(channels: int) -> nn.Sequential:
    """The paper's three conv + ReLU + 2x2 average-pool stages, flattened (3x64x64 -> 512)."""
    return nn.Sequential(
        nn.Conv2d(channels, 16, kernel_size=5, stride=2, padding=2), nn.ReLU(), nn.AvgPool2d(2),
        nn.Conv2d(16, 32, kernel_size=3, stride=1, padding=1), nn.ReLU(), nn.AvgPool2d(2),
        nn.Conv2d(32, 32, kernel_size=3, stride=1, padding=1), nn.ReLU(), nn.AvgPool2d(2),
        nn.Flatten(),
    )


@dataclass(frozen=True)
class NetworkSpec:
    """Everything needed to rebuild an :class:`ActorCritic` (saved in config.json)."""

    observation_shape: tuple[int, ...]
    action: Literal["discrete", "box"]
    action_size: int  # n of Discrete(n), or the Box's dimension
    encoder: Literal["paper_cnn", "none"]
    hidden: tuple[int, ...]
    activation: Literal["relu", "tanh"]
    action_low: tuple[float, ...] = ()  # Box bounds (the env's action space)
    action_high: tuple[float, ...] = ()

    @classmethod
    def for_spaces(cls, observation_space: spaces.Box, action_space: spaces.Space, encoder: str,
                   hidden: tuple[int, ...], activation: str) -> NetworkSpec:
        if isinstance(action_space, spaces.Discrete):
            return cls(tuple(observation_space.shape), "discrete", int(action_space.n), encoder, tuple(hidden),
                       activation)
        if isinstance(action_space, spaces.Box) and len(action_space.shape) == 1:
            return cls(tuple(observation_space.shape), "box", int(action_space.shape[0]), encoder, tuple(hidden),
                       activation, tuple(map(float, action_space.low)), tuple(map(float, action_space.high)))
        raise CheckpointError(f"no torch policy for the action space {action_space}")

    @property
    def actor_outputs(self) -> int:
        return self.action_size if self.action == "discrete" else 2 * self.action_size

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> NetworkSpec:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


def _trunk(spec: NetworkSpec, outputs: int) -> nn.Sequential:
    """One network: the encoder, the hidden layers, a linear output."""
    layers: list[nn.Module] = []
    if spec.encoder == "paper_cnn":
        convs = paper_convs(spec.observation_shape[0])
        with torch.no_grad():
            width = convs(torch.zeros(1, *spec.observation_shape)).shape[1]
        layers.append(convs)
    else:
        width = int(np.prod(spec.observation_shape))
    for units in spec.hidden:
        layers += [nn.Linear(width, units), ACTIVATIONS[spec.activation]()]
        width = units
    layers.append(nn.Linear(width, outputs))
    return nn.Sequential(*layers)


class ActorCritic(nn.Module):
    """Separate actor (action-distribution inputs) and critic (state value) networks."""

    def __init__(self, spec: NetworkSpec) -> None:
        super().__init__()
        self.spec = spec
        self.actor = _trunk(spec, spec.actor_outputs)
        self.critic = _trunk(spec, 1)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.actor(observations)

    def value(self, observations: torch.Tensor) -> torch.Tensor:
        return self.critic(observations).squeeze(-1)

    @torch.no_grad()
    def deterministic_action(self, observations: torch.Tensor) -> torch.Tensor:
        """argmax of the logits, or the Gaussian's mean clipped to [-1, 1] and scaled to the box."""
        out = self.actor(observations)
        if self.spec.action == "discrete":
            return out.argmax(-1)
        mean = out[..., : self.spec.action_size].clamp(-1.0, 1.0)
        low = torch.tensor(self.spec.action_low, dtype=mean.dtype)
        high = torch.tensor(self.spec.action_high, dtype=mean.dtype)
        return low + (mean + 1.0) * 0.5 * (high - low)


def export_folder(path: str | Path) -> Path:
    path = Path(path)
    return path if path.is_dir() else path.parent


def read_config(path: str | Path) -> dict[str, Any]:
    """The export's config.json, checked to be one."""
    config_path = export_folder(path) / CONFIG
    try:
        data = json.loads(config_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{config_path} is not a readable export config ({exc})") from exc
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError(f"{config_path} is not a {FORMAT} config (its 'format' is "
                              f"{data.get('format') if isinstance(data, dict) else None!r})")
    return data


def save_export(folder: str | Path, network: ActorCritic, config: dict[str, Any]) -> Path:
    """Write ``policy.pt`` and ``config.json`` (``config`` plus the format and network spec)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().float().clone() for k, v in network.state_dict().items()}
    torch.save(state, folder / WEIGHTS)
    full = {"format": FORMAT, **config, "network": network.spec.to_dict()}
    (folder / CONFIG).write_text(json.dumps(full, indent=2) + "\n")
    return folder


def load_network(path: str | Path) -> ActorCritic:
    """The :class:`ActorCritic` of an export, weights loaded, in eval mode."""
    folder = export_folder(path)
    spec = NetworkSpec.from_dict(read_config(folder)["network"])
    network = ActorCritic(spec)
    try:
        state = torch.load(folder / WEIGHTS, map_location="cpu", weights_only=True)
        network.load_state_dict(state)
    except (OSError, RuntimeError, EOFError, ValueError) as exc:
        raise CheckpointError(f"{folder / WEIGHTS} does not hold the weights its config describes ({exc})") from exc
    return network.eval()


# The state-dict prefixes of an SB3 model of train.network.TrackerPolicy (its own PaperCNN and
# 256-64 MLP for actor and critic) and the ActorCritic layers they are: the same layers in the
# same order (_trunk: convs, fc, ReLU, fc, ReLU, output). SB3's shared features_extractor is
# unused with separate extractors and has no counterpart.
SB3_MODEL_WEIGHTS = "policy.pth"
_SB3_PREFIXES = (
    ("pi_features_extractor.convs.", "actor.0."),
    ("mlp_extractor.policy_net.0.", "actor.1."),
    ("mlp_extractor.policy_net.2.", "actor.3."),
    ("action_net.", "actor.5."),
    ("vf_features_extractor.convs.", "critic.0."),
    ("mlp_extractor.value_net.0.", "critic.1."),
    ("mlp_extractor.value_net.2.", "critic.3."),
    ("value_net.", "critic.5."),
)


def network_from_sb3_model(path: str | Path, spec: NetworkSpec) -> ActorCritic:
    """The :class:`ActorCritic` of ``spec`` with the weights of a discrete ``python -m train``
    tracker (``model.zip``, or its run folder): the same logits and values, read without SB3.

    Discrete only: a continuous SB3 tracker has a state-independent log-std and a tanh squash
    that this network's diagonal Gaussian does not have."""
    path = Path(path)
    zip_path = path / "model.zip" if path.is_dir() else path
    if spec.action != "discrete":
        raise CheckpointError(f"only a discrete tracker converts from SB3, and this network's actions are a "
                              f"{spec.action}; start from a discrete tracker")
    try:
        with zipfile.ZipFile(zip_path) as archive:
            sb3_state = torch.load(io.BytesIO(archive.read(SB3_MODEL_WEIGHTS)), map_location="cpu",
                                   weights_only=True)
    except (OSError, KeyError, zipfile.BadZipFile, RuntimeError, EOFError) as exc:
        raise CheckpointError(f"{zip_path} is not a readable model.zip of python -m train ({exc})") from None
    state = {}
    for key, value in sb3_state.items():
        for sb3_prefix, ours in _SB3_PREFIXES:
            if key.startswith(sb3_prefix):
                state[ours + key.removeprefix(sb3_prefix)] = value.float()
                break
    network = ActorCritic(spec)
    try:
        network.load_state_dict(state)
    except RuntimeError as exc:
        raise CheckpointError(f"{zip_path} is not the paper's network for {spec.observation_shape} images and "
                              f"{spec.action_size} actions ({exc})") from None
    return network


class TorchPolicy:
    """Deterministic actions of an export (the :class:`scripted_targets.Policy` protocol)."""

    def __init__(self, path: str | Path) -> None:
        self.path = export_folder(path)
        # float64, so that the actions are the same on every CPU (pz_activetrack.policies.portable_inference)
        self.network = load_network(self.path).to(COMPUTE_DTYPE)

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, observation: Any) -> np.ndarray | int:
        with torch.no_grad():
            obs = torch.as_tensor(np.asarray(observation), dtype=COMPUTE_DTYPE).unsqueeze(0)
            action = self.network.deterministic_action(obs)[0]
        if self.network.spec.action == "discrete":
            return int(action)
        return action.numpy().astype(ACTION_DTYPE)

    def __repr__(self) -> str:
        return f"TorchPolicy({str(self.path)!r})"

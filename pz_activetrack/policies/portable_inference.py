"""Deterministic actions of a saved policy that are the same on every x86-64 CPU.

PyTorch's float32 CPU kernels (convolutions through oneDNN, matrix products through MKL
or OpenBLAS) sum in an order that depends on the instruction set they pick at run time
(AVX-512, AVX2, SSE4.1 ...). The same network then gives actions that differ in their
last bits from one CPU to another, and an episode in which a robot touches an obstacle
amplifies that into a different episode. Discrete trackers are immune almost always
(an argmax), continuous trackers and learned targets are not.

:class:`PortableActor` runs the actor in **float64** and rounds its output to float32.
Float64 kernels still sum in CPU-dependent order, but their results differ by ~1e-16
relative, so the float32 they round to is the same unless a result falls within that
distance of a float32 rounding boundary: about 1e-8 per action value, i.e. once in some
tens of thousands of 1000-step episodes. The cost is a slower forward pass (the paper's
CNN: docs/performance.md, "Portable policy inference").

Imports torch at the top: an optional part of the package (the "train" extra), imported
by :mod:`pz_activetrack.policies.sb3` and :mod:`pz_activetrack.policies.torch_policy` only when a
saved model is run.
"""

from __future__ import annotations

import os
import platform
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

# The dtype the actor computes in, and the one its actions are rounded to.
COMPUTE_DTYPE = torch.float64
ACTION_DTYPE = np.float32


class PortableActor:
    """The deterministic actions of a Stable-Baselines3 actor-critic policy, computed in
    float64 (see module docstring): what ``model.predict(obs, deterministic=True)``
    returns, to within float32 rounding, on every CPU alike.

    Works for SB3's ``ActorCriticPolicy`` family (PPO, A2C; MLP and CNN feature
    extractors, gSDE) and for :class:`train.network.TrackerPolicy` (tanh-squashed means).
    The policy is copied; the original stays as it was (float32, for training).
    """

    def __init__(self, policy) -> None:
        if not isinstance(policy.action_space, (spaces.Discrete, spaces.Box)):
            raise TypeError(f"PortableActor runs Discrete and Box policies, not {policy.action_space}")
        # a new policy from the constructor and the weights, as SB3's own load does: a deep copy
        # fails on a gSDE policy, whose exploration matrices are tensors of the autograd graph
        clone = type(policy)(**policy._get_constructor_parameters())
        clone.load_state_dict(policy.state_dict())
        self.policy = clone.to(COMPUTE_DTYPE).eval()
        self.observation_space = policy.observation_space
        self.action_space = policy.action_space
        self._image = _is_image(self.observation_space) and getattr(policy, "normalize_images", True)
        self._tanh = bool(getattr(policy, "squashes_samples", False))

    def _tensor(self, observation: Any) -> torch.Tensor:
        obs = np.asarray(observation)
        shape = self.observation_space.shape
        if obs.shape != shape and obs.ndim == 3 and obs.shape == (shape[1], shape[2], shape[0]):
            obs = obs.transpose(2, 0, 1)  # an (H, W, C) image for a channel-first model, as SB3 transposes it
        x = torch.as_tensor(np.ascontiguousarray(obs), dtype=COMPUTE_DTYPE).unsqueeze(0)
        return x / 255.0 if self._image else x

    @torch.no_grad()
    def act(self, observation: Any) -> np.ndarray | int:
        policy = self.policy
        features = policy.pi_features_extractor(self._tensor(observation))
        out = policy.action_net(policy.mlp_extractor.forward_actor(features))[0]
        if isinstance(self.action_space, spaces.Discrete):
            return int(out.argmax())
        if self._tanh:
            out = torch.tanh(out)
        action = out.numpy().astype(ACTION_DTYPE)
        if getattr(policy, "squash_output", False):
            return policy.unscale_action(action).astype(ACTION_DTYPE)
        return np.clip(action, self.action_space.low, self.action_space.high).astype(ACTION_DTYPE)


def _is_image(space: spaces.Space) -> bool:
    return (isinstance(space, spaces.Box) and space.dtype == np.uint8 and len(space.shape) == 3)


KERNEL_VARIABLES = ("ATEN_CPU_CAPABILITY", "MKL_CBWR", "ONEDNN_MAX_CPU_ISA", "MKL_ENABLE_INSTRUCTIONS",
                    "OPENBLAS_CORETYPE")


def inference_environment() -> dict[str, Any]:
    """The CPU and kernel settings an evaluation ran under, for the records it writes:
    with float64 actors they do not change an episode, and this says so checkably."""
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            model = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), "")
    except OSError:
        pass
    return {"actor_dtype": str(COMPUTE_DTYPE).removeprefix("torch."), "torch": torch.__version__,
            "cpu": model or platform.processor() or platform.machine(),
            "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "kernel_variables": {k: os.environ[k] for k in KERNEL_VARIABLES if k in os.environ}}

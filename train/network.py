"""The paper's network (Fig. 2) as Stable-Baselines3 parts.

Actor and critic are **separate** networks of the same shape: three 2D convolutions,
each followed by ReLU and 2x2 average pooling (the paper uses average pooling "to
avoid discarding potentially useful information"), then three fully connected layers
with ReLU after each hidden one. The actor's last layer has ``(2k+1)^2`` logits
(discrete) or the 2 means of a Gaussian whose samples are squashed by ``tanh`` to
[-1, 1] (continuous; the paper passes the continuous output through tanh); the critic's
last layer is the value. Layer sizes are not given in the paper; ours:

    image 3x64x64 (scaled to [0, 1])
    conv 5x5/2, 16 -> ReLU -> avgpool 2   -> 16x16x16
    conv 3x3/1, 32 -> ReLU -> avgpool 2   -> 32x8x8
    conv 3x3/1, 32 -> ReLU -> avgpool 2   -> 32x4x4 = 512
    fc 256 -> ReLU -> fc 64 -> ReLU -> fc out

Precision: :func:`use_bfloat16` makes a policy's two CNNs compute in bfloat16 (autocast,
with channels-last weights and inputs; their outputs and the MLPs stay float32). On
CPUs with AMX / AVX512-BF16 this shortens the PPO update (docs/performance.md);
it is a training-time setting (``TrainConfig.cnn_precision``) and is not saved with
the model: a loaded model computes in float32 unless it is switched on again.

Continuous actions (``squash``): with ``"sample"`` (what training uses) the policy is a
*squashed Gaussian*: the learner stores the Gaussian sample ``u``, the env receives
``tanh(u)``, and the log-probability is the Gaussian's minus ``sum log(1 - tanh(u)^2)``
(the change of variables), so exploration and evaluation (``tanh(mean)``) act through
the same squashing and no sample is clipped. PPO's ratio is exact, as it compares two
log-probabilities of the same stored ``u``. ``"mean"`` is the earlier scheme (tanh on
the mean, samples clipped to the box), kept so that models saved with it load and act
as they were trained.

Table I gives the actor and the critic their own learning rates (1e-4 / 3e-4). SB3 has
one optimizer per policy, so :class:`TrackerPolicy` builds it with two parameter groups,
and :class:`train.ppo.TrackerPPO` keeps each group at its own rate.
"""

from __future__ import annotations

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import DiagGaussianDistribution, sum_independent_dims
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from pz_activetrack.policies.torch_policy import paper_convs

FC_SIZES = (256, 64)  # the two hidden fully connected layers; the third is the output
SQUASHES = ("sample", "mean")
TANH_EPS = 1e-6  # keeps log(1 - tanh(u)^2) finite where tanh saturates in float32


class TanhGaussianDistribution(DiagGaussianDistribution):
    """A diagonal Gaussian over ``u`` whose actions are ``tanh(u)``: samples and the mode
    stay in ``u`` (the learner stores them), log-probabilities are those of ``tanh(u)``.
    There is no closed-form entropy (SB3's PPO then uses ``-E[log p]``)."""

    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        correction = sum_independent_dims(th.log(1.0 - th.tanh(actions) ** 2 + TANH_EPS))
        return super().log_prob(actions) - correction

    def entropy(self) -> None:
        return None

    def log_prob_from_params(self, mean_actions: th.Tensor, log_std: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        actions = self.actions_from_params(mean_actions, log_std)
        return actions, self.log_prob(actions)


class PaperCNN(BaseFeaturesExtractor):
    """Three conv + ReLU + average-pool stages, flattened (see module docstring)."""

    def __init__(self, observation_space: spaces.Box, features_dim: int = 0) -> None:
        convs = paper_convs(observation_space.shape[0])  # SB3 hands images over channel-first
        with th.no_grad():
            n_flat = convs(th.zeros(1, *observation_space.shape)).shape[1]
        super().__init__(observation_space, n_flat)
        self.convs = convs
        self.bfloat16 = False  # see use_bfloat16

    def forward(self, observations: th.Tensor) -> th.Tensor:
        if not self.bfloat16:
            return self.convs(observations)
        observations = observations.contiguous(memory_format=th.channels_last)
        with th.autocast(observations.device.type, dtype=th.bfloat16):
            return self.convs(observations).float()


def bfloat16_is_fast(device: str | th.device) -> bool:
    """True where bfloat16 convolutions run in hardware: a CUDA GPU that supports them,
    or a CPU with AMX or AVX512-BF16 (e.g. Intel Sapphire Rapids and later)."""
    device = th.device(device)
    if device.type == "cuda":
        return th.cuda.is_bf16_supported()
    if device.type == "cpu":
        return bool(th.cpu._is_amx_tile_supported() or th.cpu._is_avx512_bf16_supported())
    return False


def use_bfloat16(policy: ActorCriticPolicy, on: bool = True) -> None:
    """Switch the policy's CNN feature extractors to bfloat16 autocast (or back)."""
    for module in policy.modules():
        if isinstance(module, PaperCNN):
            module.bfloat16 = on
            module.convs.to(memory_format=th.channels_last if on else th.contiguous_format)


class TrackerPolicy(ActorCriticPolicy):
    """Separate actor and critic (:class:`PaperCNN` + 256-64 MLP each), a squashed
    Gaussian for continuous actions (``squash``, see the module docstring), one optimizer
    with two parameter groups."""

    def __init__(self, observation_space, action_space, lr_schedule, actor_lr: float = 1e-4,
                 critic_lr: float = 3e-4, squash: str = "mean", **kwargs) -> None:
        # "mean" by default so that models saved before the squash option load as trained;
        # training passes squash="sample" (train.run.build_model)
        if squash not in SQUASHES:
            raise ValueError(f"squash must be one of {SQUASHES}, got {squash!r}")
        self.actor_lr, self.critic_lr, self.squash = actor_lr, critic_lr, squash
        kwargs.setdefault("features_extractor_class", PaperCNN)
        kwargs.setdefault("net_arch", {"pi": list(FC_SIZES), "vf": list(FC_SIZES)})
        kwargs.setdefault("activation_fn", nn.ReLU)
        kwargs["share_features_extractor"] = False
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    @property
    def squashes_samples(self) -> bool:
        return isinstance(self.action_space, spaces.Box) and self.squash == "sample"

    def _build(self, lr_schedule) -> None:
        if self.squashes_samples:
            self.action_dist = TanhGaussianDistribution(int(np.prod(self.action_space.shape)))
        super()._build(lr_schedule)
        if isinstance(self.action_space, spaces.Box) and self.squash == "mean":
            self.action_net = nn.Sequential(self.action_net, nn.Tanh())
        actor, critic = self.actor_parameters(), self.critic_parameters()
        self.optimizer = self.optimizer_class(
            [{"params": actor, "lr": self.actor_lr, "name": "actor"},
             {"params": critic, "lr": self.critic_lr, "name": "critic"}],
            **self.optimizer_kwargs,
        )

    def actor_parameters(self) -> list[nn.Parameter]:
        modules = [self.pi_features_extractor, self.mlp_extractor.policy_net, self.action_net]
        params = [p for m in modules for p in m.parameters()]
        if hasattr(self, "log_std"):
            params.append(self.log_std)
        return params

    def critic_parameters(self) -> list[nn.Parameter]:
        modules = [self.vf_features_extractor, self.mlp_extractor.value_net, self.value_net]
        return [p for m in modules for p in m.parameters()]

    def env_actions(self, actions: np.ndarray) -> np.ndarray:
        """What the env receives for the learner's stored actions: ``tanh(u)`` for the
        squashed Gaussian, samples clipped to the box for ``squash="mean"``."""
        if self.squashes_samples:
            return np.tanh(actions)
        if isinstance(self.action_space, spaces.Box):
            return np.clip(actions, self.action_space.low, self.action_space.high)
        return actions

    def _predict(self, observation, deterministic: bool = False) -> th.Tensor:
        actions = super()._predict(observation, deterministic)
        return th.tanh(actions) if self.squashes_samples else actions

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        data.update(actor_lr=self.actor_lr, critic_lr=self.critic_lr, squash=self.squash)
        return data

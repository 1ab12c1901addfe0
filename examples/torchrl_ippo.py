"""IPPO with plain TorchRL: the tracker and the target learn at once, each its own group with
its own actor, critic, GAE and clipped PPO loss.

Tested with torchrl==0.15.0, tensordict==0.15.7, torch==2.13.0 (CPU), gymnasium==1.4.0,
pettingzoo==1.27.0, sapien==3.0.3, Python 3.11 (every pin: compat/torchrl.txt).

    scripts/compat.sh torchrl                                 # builds .venv-compat/torchrl, runs this
    .venv-compat/torchrl/bin/python examples/torchrl_ippo.py --iterations 2 --action-type continuous

TorchRL's PettingZooWrapper takes the env as it is: with ``image_layout="chw"`` and
``image_dtype="float32"`` the image needs no transform, and ``return_state=True`` adds the
env's global state (``env.state()``) for centralised critics (MAPPO; IPPO ignores it). The
groups are the agent-name prefixes: ``tracker`` and ``target``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Literal

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch loads: see docs/marl.md, "Pitfalls"

import torch
import tyro
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement
from torchrl.envs import PettingZooWrapper, RewardSum, TransformedEnv
from torchrl.envs.utils import check_env_specs
from torchrl.modules import OneHotCategorical, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss, ValueEstimators

import pz_activetrack
from pz_activetrack.policies.torch_policy import ActorCritic, NetworkSpec

GROUPS = ("tracker", "target")
NETWORKS = {"tracker": {"encoder": "paper_cnn", "hidden": (256, 64), "activation": "relu"},
            "target": {"encoder": "none", "hidden": (64, 64), "activation": "tanh"}}


@dataclass(frozen=True)
class Args:
    iterations: int = 2
    action_type: Literal["discrete", "continuous"] = "discrete"
    frames: int = 200
    """env steps per iteration"""
    max_cycles: int = 100


class LeadingDims(nn.Module):
    """Runs ``net`` on (..., *shape) inputs: TorchRL keeps a group dimension of 1 in front,
    and Conv2d takes only (N, C, H, W)."""

    def __init__(self, net: nn.Module, ndim: int) -> None:
        super().__init__()
        self.net, self.ndim = net, ndim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lead = x.shape[: x.dim() - self.ndim]
        return self.net(x.reshape(-1, *x.shape[x.dim() - self.ndim:])).reshape(*lead, -1)


def make_env(args: Args) -> TransformedEnv:
    env = pz_activetrack.parallel_env(action_type=args.action_type, max_cycles=args.max_cycles,
                                      image_layout="chw", image_dtype="float32")
    # categorical_actions=False: the discrete tracker's action is one-hot (OneHotCategorical below)
    wrapped = PettingZooWrapper(env, seed=0, categorical_actions=False, return_state=True)
    return TransformedEnv(wrapped, RewardSum(in_keys=[(g, "reward") for g in GROUPS],
                                             out_keys=[(g, "episode_reward") for g in GROUPS]))


def actor_and_critic(env, group: str, action_type: str):
    obs_spec = env.observation_spec[group, "observation"]
    act_spec = env.full_action_spec[group, "action"]
    discrete = group == "tracker" and action_type == "discrete"
    # the spaces without the group dimension, as pz_activetrack.policies.torch_policy.NetworkSpec wants them
    obs_shape = tuple(obs_spec.shape[1:])
    n = act_spec.shape[-1]
    spec = NetworkSpec(obs_shape, "discrete" if discrete else "box", n, **NETWORKS[group],
                       action_low=(-1.0,) * n, action_high=(1.0,) * n)
    nets = ActorCritic(spec)
    actor_net = LeadingDims(nets.actor, len(obs_shape))
    critic = ValueOperator(LeadingDims(nets.critic, len(obs_shape)), in_keys=[(group, "observation")],
                           out_keys=[(group, "state_value")])
    if discrete:
        module = TensorDictModule(actor_net, in_keys=[(group, "observation")], out_keys=[(group, "logits")])
        actor = ProbabilisticActor(module, spec=act_spec, in_keys=[(group, "logits")], out_keys=[(group, "action")],
                                   distribution_class=OneHotCategorical, return_log_prob=True,
                                   log_prob_key=(group, "action_log_prob"))
    else:
        module = TensorDictModule(nn.Sequential(actor_net, NormalParamExtractor()),
                                  in_keys=[(group, "observation")], out_keys=[(group, "loc"), (group, "scale")])
        actor = ProbabilisticActor(module, spec=act_spec, in_keys=[(group, "loc"), (group, "scale")],
                                   out_keys=[(group, "action")], distribution_class=TanhNormal,
                                   distribution_kwargs={"low": act_spec.space.low, "high": act_spec.space.high},
                                   return_log_prob=True, log_prob_key=(group, "action_log_prob"))
    return actor, critic


def main(args: Args) -> None:
    torch.manual_seed(0)
    env = make_env(args)
    check_env_specs(env)
    print("groups:", env.group_map, "| state:", env.observation_spec["state"].shape)
    actors, losses, optimizers = {}, {}, {}
    for g in GROUPS:
        actors[g], critic = actor_and_critic(env, g, args.action_type)
        loss = ClipPPOLoss(actor_network=actors[g], critic_network=critic, clip_epsilon=0.2, entropy_coeff=1e-3,
                           normalize_advantage=True)
        loss.set_keys(reward=(g, "reward"), action=(g, "action"), sample_log_prob=(g, "action_log_prob"),
                      value=(g, "state_value"), done=(g, "done"), terminated=(g, "terminated"))
        loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.95)
        losses[g], optimizers[g] = loss, torch.optim.Adam(loss.parameters(), 3e-4)

    collector = Collector(env, TensorDictSequential(*actors.values()), frames_per_batch=args.frames,
                          total_frames=args.frames * args.iterations)
    for iteration, batch in enumerate(collector, start=1):
        for g in GROUPS:
            with torch.no_grad():
                losses[g].value_estimator(batch, params=losses[g].critic_network_params,
                                          target_params=losses[g].target_critic_network_params)
            buffer = ReplayBuffer(storage=LazyTensorStorage(args.frames), sampler=SamplerWithoutReplacement(),
                                  batch_size=100)
            buffer.extend(batch.reshape(-1))
            for _epoch in range(2):
                for minibatch in buffer:
                    out = losses[g](minibatch)
                    total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                    optimizers[g].zero_grad()
                    total.backward()
                    nn.utils.clip_grad_norm_(losses[g].parameters(), 1.0)
                    optimizers[g].step()
        collector.update_policy_weights_()
        done = batch["next", "done"].squeeze(-1)
        returns = {g: batch["next", g, "episode_reward"][done].mean().item() if done.any() else float("nan")
                   for g in GROUPS}
        print(f"iteration {iteration}: {batch.numel()} env steps, {int(done.sum())} episodes ended, "
              f"return tracker {returns['tracker']:.3f} / target {returns['target']:.3f}")
    collector.shutdown()
    env.close()


if __name__ == "__main__":
    main(tyro.cli(Args))

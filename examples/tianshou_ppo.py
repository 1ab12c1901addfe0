"""Tracker-only PPO with Tianshou (the target is the setup's scripted one).

Tested with tianshou==2.0.1, torch==2.13.0 (CPU), gymnasium==1.4.0, pettingzoo==1.27.0,
sapien==3.0.3, Python 3.11 (every pin: compat/tianshou.txt).

    scripts/compat.sh tianshou                                # builds .venv-compat/tianshou, runs this
    .venv-compat/tianshou/bin/python examples/tianshou_ppo.py --iterations 2 --action-type continuous

Only the tracker learns: Tianshou's multi-agent path (``tianshou.env.PettingZooEnv``) asserts
that all agents share one observation and one action space, and the tracker's image and the
target's 15 floats cannot (padding an image against a vector means nothing); that is a
Tianshou limit. The single-agent Gymnasium env ``pz_activetrack/Tracker-v0`` drives the target
with the setup's scripted policy and gives the image as the CNN takes it
(``image_layout="chw"``, ``image_dtype="float32"``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch loads: see docs/marl.md, "Pitfalls"

import gymnasium as gym
import numpy as np
import torch
import tyro
from tianshou.algorithm.modelfree.ppo import PPO
from tianshou.algorithm.modelfree.reinforce import ProbabilisticActorPolicy
from tianshou.algorithm.optim import AdamOptimizerFactory
from tianshou.data import Collector, VectorReplayBuffer
from tianshou.env import DummyVectorEnv
from tianshou.trainer import OnPolicyTrainerParams
from tianshou.utils.net.common import ModuleWithVectorOutput
from tianshou.utils.net.continuous import ContinuousActorProbabilistic
from tianshou.utils.net.discrete import DiscreteActor, DiscreteCritic
from torch import nn

import pz_activetrack
from pz_activetrack.policies.torch_policy import paper_convs


@dataclass(frozen=True)
class Args:
    iterations: int = 2
    """Tianshou epochs, each one collect of --steps env steps and one PPO update"""
    action_type: Literal["discrete", "continuous"] = "discrete"
    steps: int = 200
    max_cycles: int = 100
    setup: str = "setup1"
    out: Path = Path("runs/examples/tianshou")


class PaperEncoder(ModuleWithVectorOutput):
    """The paper's CNN (conv + 2x2 average pooling, pz_activetrack.policies.torch_policy) and fc 256-64."""

    def __init__(self) -> None:
        super().__init__(output_dim=64)
        self.net = nn.Sequential(paper_convs(3), nn.Linear(512, 256), nn.ReLU(), nn.Linear(256, 64), nn.ReLU())

    def forward(self, obs, state=None, info=None):
        # Tianshou hands over the numpy batch as the env gives it: (B, 3, 64, 64) float32 in [0, 1]
        return self.net(torch.as_tensor(np.asarray(obs))), state


def main(args: Args) -> None:
    torch.manual_seed(0)

    def make_env():
        return gym.make(pz_activetrack.TRACKER_ENV_ID, setup=args.setup, action_type=args.action_type,
                        max_cycles=args.max_cycles, image_layout="chw", image_dtype="float32")

    train_envs, test_envs = DummyVectorEnv([make_env]), DummyVectorEnv([make_env])
    env = make_env()
    # DiscreteCritic is a plain V(s) for either action type (ContinuousCritic is a Q(s, a))
    critic = DiscreteCritic(preprocess_net=PaperEncoder())
    if args.action_type == "continuous":
        actor = ContinuousActorProbabilistic(preprocess_net=PaperEncoder(), action_shape=env.action_space.shape,
                                             unbounded=True)

        def dist_fn(loc_scale):  # Tianshou 2.0 passes one argument, the (loc, scale) pair
            loc, scale = loc_scale
            return torch.distributions.Independent(torch.distributions.Normal(loc, scale), 1)
    else:
        actor = DiscreteActor(preprocess_net=PaperEncoder(), action_shape=env.action_space.n, softmax_output=False)

        def dist_fn(logits):
            return torch.distributions.Categorical(logits=logits)

    policy = ProbabilisticActorPolicy(actor=actor, dist_fn=dist_fn, action_space=env.action_space,
                                      observation_space=env.observation_space, action_scaling=False,
                                      action_bound_method="clip" if args.action_type == "continuous" else None)
    algorithm = PPO(policy=policy, critic=critic, optim=AdamOptimizerFactory(lr=3e-4), eps_clip=0.2,
                    gae_lambda=0.95, gamma=0.99, max_batchsize=args.steps)
    result = algorithm.run_training(OnPolicyTrainerParams(
        training_collector=Collector(algorithm, train_envs, VectorReplayBuffer(args.steps, len(train_envs))),
        test_collector=Collector(algorithm, test_envs),
        max_epochs=args.iterations, epoch_num_steps=args.steps, collection_step_num_env_steps=args.steps,
        update_step_num_repetitions=2, batch_size=100, test_step_num_episodes=1, test_in_training=False,
    ))
    print(result)
    args.out.mkdir(parents=True, exist_ok=True)
    torch.save(policy.state_dict(), args.out / f"tracker_{args.action_type}.pt")
    env.close()


if __name__ == "__main__":
    main(tyro.cli(Args))

"""Multi-agent PPO with Ray RLlib: the tracker and the target learn at once, each its own policy.

Tested with ray[rllib]==2.61.0, torch==2.13.0 (CPU), gymnasium==1.2.2, pettingzoo==1.27.0,
sapien==3.0.3, Python 3.11 (every pin: compat/rllib.txt).

    scripts/compat.sh rllib                                   # builds .venv-compat/rllib, runs this
    .venv-compat/rllib/bin/python examples/rllib_ppo.py --iterations 2 --num-env-runners 2

The env hands the tracker's image over as a torch CNN takes it (``image_layout="chw"``,
``image_dtype="float32"``), so RLlib's own PettingZoo wrapper takes the env as it is. RLlib's
model catalog has no pooling layers, so the paper's network (conv + 2x2 average pooling,
separate actor and critic) is a small custom RLModule around ``pz_activetrack.policies.torch_policy``.
For longer runs, checkpoints, resuming and exports: ``python -m train.rllib`` (docs/selfplay.md).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Literal

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch loads: see docs/marl.md, "Pitfalls"

import ray
import tyro
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis import ValueFunctionAPI
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
from ray.tune.registry import register_env

import pz_activetrack
from pz_activetrack.policies.torch_policy import ActorCritic, NetworkSpec


@dataclass(frozen=True)
class Args:
    iterations: int = 2
    action_type: Literal["discrete", "continuous"] = "discrete"
    num_env_runners: int = 0
    """sampling processes (0: sample in this process)"""
    train_batch_size: int = 200
    max_cycles: int = 100
    out: str = "runs/examples/rllib_ppo"


class PaperModule(TorchRLModule, ValueFunctionAPI):
    """The paper's actor and critic; RLlib picks Categorical / DiagGaussian from the action space."""

    def setup(self):
        layers = {k: self.model_config[k] for k in ("encoder", "hidden", "activation")}  # RLlib adds its defaults
        self.net = ActorCritic(NetworkSpec.for_spaces(self.observation_space, self.action_space, **layers))

    def _forward(self, batch, **kwargs):
        return {Columns.ACTION_DIST_INPUTS: self.net(batch[Columns.OBS])}

    def compute_values(self, batch, embeddings=None):
        return self.net.value(batch[Columns.OBS])


def make_env(config: dict) -> ParallelPettingZooEnv:
    return ParallelPettingZooEnv(pz_activetrack.parallel_env(image_layout="chw", image_dtype="float32", **config))


def main(args: Args) -> None:
    register_env("pz_activetrack", make_env)
    networks = {"tracker": {"encoder": "paper_cnn", "hidden": (256, 64), "activation": "relu"},
                "target": {"encoder": "none", "hidden": (64, 64), "activation": "tanh"}}
    config = (
        PPOConfig()
        .environment("pz_activetrack", env_config={"action_type": args.action_type, "max_cycles": args.max_cycles})
        .env_runners(num_env_runners=args.num_env_runners, num_cpus_per_env_runner=1)
        .training(train_batch_size_per_learner=args.train_batch_size, minibatch_size=100, num_epochs=2)
        .multi_agent(policies={"tracker", "target"},
                     policy_mapping_fn=lambda agent_id, episode, **kw: agent_id.split("_")[0])
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={
            name: RLModuleSpec(module_class=PaperModule, model_config=layers) for name, layers in networks.items()}))
    )
    # address="local": a private Ray instance; num_cpus: one per env runner plus this process
    ray.init(address="local", num_cpus=max(os.cpu_count() or 1, args.num_env_runners + 1), include_dashboard=False)
    algo = config.build_algo()
    for _ in range(args.iterations):
        result = algo.train()
        runners = result["env_runners"]
        returns = runners.get("module_episode_returns_mean", {})
        print(f"iteration {algo.iteration}: env steps {runners['num_env_steps_sampled_lifetime']}, "
              f"episode length {runners.get('episode_len_mean')}, "
              f"return tracker {returns.get('tracker')} / target {returns.get('target')}")
    print("checkpoint:", algo.save_to_path(os.path.abspath(args.out)))
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main(tyro.cli(Args))

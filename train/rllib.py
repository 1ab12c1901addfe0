"""``python -m train.rllib``: the tracker and the target learn at once, each its own PPO
policy (Ray RLlib, multi-agent, new API stack), on any setup by name.

    python -m train.rllib --setup setup1 --iterations 100 --num-env-runners 2 --out runs/selfplay
    python -m train.rllib --out runs/selfplay --resume --iterations 150      # continue, extend
    ray start --head && python -m train.rllib --address auto --num-env-runners 8   # a cluster

Both agents act in ``pz_activetrack.envs.setups.make_parallel_env(setup)`` (the setup's world,
no scripted target) with the rewards the env gives: the tracker's reward and the
target's ``-1 x`` it (zero-sum), plus the target-reward terms of ``target_reward``
(:class:`pz_activetrack.config.TargetRewardConfig`: the rules of docs/adversarial.md).
Policies, networks as the paper's (separate actor and critic,
:mod:`pz_activetrack.policies.torch_policy`): ``tracker`` (the CNN, on the image as the
env gives it with ``image_layout="chw"``, ``image_dtype="float32"``) and ``target`` (a
64-64 tanh MLP on its 15 floats, and the scan and tracker's view that
``target_observation`` adds). RLlib's catalog cannot build them (its CNN has no
pooling), hence :class:`PaperRLModule`. ``--init-tracker`` starts the tracker from a
trained one (a discrete SB3 tracker is converted:
:func:`pz_activetrack.policies.torch_policy.network_from_sb3_model`), so that this
method and the alternating arms race (``experiments.arms_race``) start from the same
weights. RLlib's advantage estimation takes one ``gamma`` for both policies.

The simultaneous counterpart of the arms race on ``crowd_train`` (docs/hardening.md)::

    python -m train.rllib --setup crowd_train --init-tracker crowd_discrete_td --tracker-lr 1e-4 \
        --scan-rays 16 --tracker-view --zero-sum-with negative --tracked-step-penalty 0.5 --lost-bonus 1.0 \
        --far-penalty-per-m 1.0 --near-distance-m 1.0 --region-penalty-per-m 1.0 --region-radius-m 1.5 \
        --touch-penalty 1.0 --hidden-reward 0.3 --iterations 143 --num-env-runners 2 --out runs/rllib_crowd

Written to ``--out``: ``config.json`` (this run's config), ``progress.csv`` and TensorBoard
logs (``tb/``) per iteration, ``checkpoint/`` (RLlib's, every ``checkpoint_every``
iterations and at the end: ``--resume`` continues from it) and ``export/`` (the learned
tracker and target as torch exports that ``python -m eval`` loads without Ray:
:mod:`pz_activetrack.policies.torch_policy`), rewritten with every checkpoint.

Sampling scales over ``--num-env-runners`` processes (0: in this process), on this
machine or on a Ray cluster joined with ``--address``; the learner stays in this process.
This module needs Ray (``compat/rllib.txt``: ``scripts/compat.sh rllib``), which the main
venv does not have (RLlib pins gymnasium 1.2.2): nothing else imports it.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import ray
import torch
import tyro
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis import ValueFunctionAPI
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
from ray.tune.registry import register_env
from tensorboardX import SummaryWriter

from pz_activetrack.config import TargetObservationConfig, TargetRewardConfig
from pz_activetrack.envs import setups
from pz_activetrack.exceptions import ConfigError, RunNotFoundError
from pz_activetrack.policies.export_files import is_torch_export
from pz_activetrack.policies.torch_policy import (
    ActorCritic,
    NetworkSpec,
    load_network,
    network_from_sb3_model,
    save_export,
)
from pz_activetrack.sim.scene import TARGET, TRACKER
from pz_activetrack.tools import home
from pz_activetrack.tools.cli import parse, run_main
from pz_activetrack.tools.runs import git_commit, package_versions

from .config import ActionTypeName, RewardName, SetupName

PROG = "python -m train.rllib"
ENV_NAME = "pz_activetrack_setup"
POLICIES = ("tracker", "target")
# The networks of the two policies (pz_activetrack.policies.torch_policy.NetworkSpec fields)
NETWORKS = {
    "tracker": {"encoder": "paper_cnn", "hidden": (256, 64), "activation": "relu"},
    "target": {"encoder": "none", "hidden": (64, 64), "activation": "tanh"},
}
# Env options for RLlib: the image as a torch CNN takes it (no cast or transpose in the model)
IMAGE_OPTIONS = {"image_layout": "chw", "image_dtype": "float32"}
PROGRESS_COLUMNS = ("iteration", "env_steps", "episodes", "wall_s", "env_steps_per_s", "episode_len_mean",
                    "tracker_return_mean", "target_return_mean", "lost_rate", "distance_error_m",
                    "tracker_policy_loss", "tracker_vf_loss", "tracker_entropy",
                    "target_policy_loss", "target_vf_loss", "target_entropy")


@dataclass(frozen=True)
class RLlibConfig:
    """Multi-agent PPO of tracker and target (saved as config.json["train"])."""

    setup: SetupName = "setup1"
    """world of the episodes (pz_activetrack.envs.setups; its scripted target is not used: the target learns)"""
    action_type: ActionTypeName = "discrete"
    """tracker action space (the target's is always 2 continuous wheel speeds)"""
    reward: RewardName = "td"
    """tracker reward (the target gets -1 x it): negative, hint or td (the env's default)"""
    target_max_wheel_fraction: float = 0.6
    """target wheel-speed limit, a fraction of the tracker's: 0.6 is the scripted targets' top speed and the
    shipped adversary's limit, so the target cannot win by simply outrunning the tracker"""
    max_cycles: int | None = None
    """episode length (None: the setup's, 1000)"""
    iterations: int = 100
    """training iterations (each samples train_batch_size env steps, then updates both policies)"""
    train_batch_size: int = 2000
    """env steps per iteration"""
    minibatch_size: int = 128
    """samples per gradient step"""
    num_epochs: int = 5
    """passes over each iteration's samples"""
    gamma: float = 0.95
    """discount factor of both policies"""
    gae_lambda: float = 0.95
    """GAE lambda"""
    tracker_lr: float = 3e-4
    """tracker learning rate (actor and critic: RLlib has one optimizer per policy)"""
    target_lr: float = 3e-4
    """target learning rate"""
    clip_param: float = 0.2
    """PPO clip parameter"""
    entropy_coeff: float = 0.0
    """entropy bonus of both policies"""
    num_envs_per_env_runner: int = 1
    """envs stepped together in each env runner"""
    seed: int = 0
    """seed of RLlib, torch and the envs"""
    checkpoint_every: int = 10
    """iterations between checkpoints (and exports)"""
    init_tracker: str | None = None
    """start the tracker from these weights: a shipped discrete tracker's name, the model.zip (or run folder) of a
    discrete python -m train run, or a torch export of the same network; None: fresh weights. The target always
    starts fresh"""
    target_observation: TargetObservationConfig = field(default_factory=TargetObservationConfig)
    """what the target observes beyond its 15 floats (pz_activetrack.config.TargetObservationConfig: a scan of
    obstacles and robots, the tracker's view of it); default: nothing more"""
    target_reward: TargetRewardConfig = field(default_factory=TargetRewardConfig)
    """the target's reward beyond -1 x the tracker's (pz_activetrack.config.TargetRewardConfig: the rules and
    shaping of docs/adversarial.md, e.g. a touch penalty for pushing the tracker); default: pure zero-sum"""

    def __post_init__(self) -> None:
        for name in ("iterations", "train_batch_size", "minibatch_size", "num_epochs", "num_envs_per_env_runner",
                     "checkpoint_every"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ConfigError(f"{name} must be an int >= 1, got {getattr(self, name)!r}")
        if self.max_cycles is not None and self.max_cycles < 1:
            raise ConfigError(f"max_cycles must be >= 1, got {self.max_cycles}")
        for name in ("gamma", "gae_lambda"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        for name in ("tracker_lr", "target_lr", "clip_param"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0 < self.target_max_wheel_fraction <= 1:
            raise ConfigError(f"target_max_wheel_fraction must be in (0, 1], got {self.target_max_wheel_fraction}")

    def env_options(self) -> dict[str, Any]:
        """``setups.make_parallel_env`` keyword arguments besides the setup's."""
        options = {"action_type": self.action_type, "reward": self.reward,
                   "target_max_wheel_fraction": self.target_max_wheel_fraction, **IMAGE_OPTIONS}
        if self.max_cycles is not None:
            options["max_cycles"] = self.max_cycles
        if self.target_observation != TargetObservationConfig():
            options["target_observation"] = dataclasses.asdict(self.target_observation)
        if self.target_reward != TargetRewardConfig():
            options["target_reward"] = dataclasses.asdict(self.target_reward)
        return options

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RLlibConfig:
        data = dict(data)
        for name, kind in (("target_observation", TargetObservationConfig), ("target_reward", TargetRewardConfig)):
            if isinstance(data.get(name), dict):
                data[name] = kind(**data[name])
        return cls(**data)


@dataclass(frozen=True)
class RLlibCommand:
    """Train tracker and target at once with multi-agent PPO (Ray RLlib) on a pz-activetrack setup."""

    config: RLlibConfig = field(default_factory=RLlibConfig)
    out: Path | None = None
    """output folder (default runs/rllib_<setup>_<action type>_<reward>)"""
    resume: bool = False
    """continue the run in --out from its checkpoint with its saved configuration; only --iterations may
    change, to extend the budget"""
    num_env_runners: int = 0
    """sampling processes (0: sample in this process); may change on --resume"""
    address: str | None = None
    """Ray cluster to join (e.g. auto, or HEAD_IP:6379 after `ray start --head`); None: a private local one"""
    progress: bool = True
    """print one line per iteration"""

    def output(self) -> Path:
        c = self.config
        return self.out or Path("runs") / f"rllib_{c.setup}_{c.action_type}_{c.reward}"


# ---------------------------------------------------------------------------- env and model
def make_env(env_config: dict) -> ParallelPettingZooEnv:
    """Both agents in the setup's world (called in every env runner)."""
    return ParallelPettingZooEnv(setups.make_parallel_env(env_config["setup"], **env_config["options"]))


def policy_of(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    return "tracker" if agent_id.startswith("tracker") else "target"


class PaperRLModule(TorchRLModule, ValueFunctionAPI):
    """RLlib's view of :class:`pz_activetrack.policies.torch_policy.ActorCritic`: the actor gives the
    action-distribution inputs (RLlib picks Categorical or DiagGaussian from the action
    space), the critic the value. The whole network is kept in the env runners too (they
    ignore ``inference_only``), so their copy equals the learner's after each sync."""

    def setup(self) -> None:
        # RLlib merges its default model config into ours: take only the network's fields
        ours = {k: self.model_config[k] for k in NETWORKS["tracker"]}
        spec = NetworkSpec.for_spaces(self.observation_space, self.action_space, **ours)
        init = self.model_config.get("init_weights")
        self.net = initial_network(init, spec) if init else ActorCritic(spec)

    def _forward(self, batch: dict, **kwargs: Any) -> dict:
        return {Columns.ACTION_DIST_INPUTS: self.net(batch[Columns.OBS])}

    def compute_values(self, batch: dict, embeddings: Any = None) -> torch.Tensor:
        return self.net.value(batch[Columns.OBS])


def initial_network(path: str, spec: NetworkSpec) -> ActorCritic:
    """The network of ``spec`` with the weights of ``path``: a torch export of that very network,
    or a discrete python -m train model (converted, the same logits)."""
    if is_torch_export(path):
        network = load_network(path).train()
        if network.spec != spec:
            raise ConfigError(f"--init-tracker {path} is a network for {network.spec.observation_shape} and "
                              f"{network.spec.action_size} {network.spec.action} actions; this run's tracker needs "
                              f"{spec.observation_shape} and {spec.action_size} {spec.action} actions")
        return network
    return network_from_sb3_model(path, spec)


def resolve_init_tracker(config: RLlibConfig) -> RLlibConfig:
    """``init_tracker`` as a path (a shipped name resolved), checked to load into this run's
    tracker before Ray starts."""
    if config.init_tracker is None:
        return config
    path = Path(home.resolve_tracker(config.init_tracker))
    if not path.exists():
        raise ConfigError(f"--init-tracker {config.init_tracker}: no such tracker (a shipped name, a model.zip, a run "
                          f"folder or a torch export)")
    env = setups.make_parallel_env(config.setup, **config.env_options())  # spaces only: no scene is built
    spec = NetworkSpec.for_spaces(env.observation_space(TRACKER), env.action_space(TRACKER), **NETWORKS["tracker"])
    env.close()
    initial_network(str(path), spec)
    return dataclasses.replace(config, init_tracker=str(path))


class TrackingMetrics(RLlibCallback):
    """Per episode: whether the target was lost and the mean distance error |d - 0.2 m|
    (the paper's metrics), beside RLlib's returns and lengths."""

    def on_episode_step(self, *, episode, **kwargs) -> None:
        info = episode.get_infos(-1).get(TRACKER)
        if info and "distance_error" in info:
            episode.custom_data.setdefault("distance_error", []).append(float(info["distance_error"]))

    def on_episode_end(self, *, episode, metrics_logger=None, **kwargs) -> None:
        if metrics_logger is None:
            return
        metrics_logger.log_value("lost", float(episode.is_terminated), reduce="mean", window=100)
        errors = episode.custom_data.get("distance_error")
        if errors:
            metrics_logger.log_value("distance_error_m", float(np.mean(errors)), reduce="mean", window=100)


def model_config(config: RLlibConfig, policy: str) -> dict[str, Any]:
    """The policy's network fields, and for the tracker the weights it starts from."""
    extra = {"init_weights": config.init_tracker} if policy == "tracker" and config.init_tracker else {}
    return {**NETWORKS[policy], **extra}


def build_config(config: RLlibConfig, num_env_runners: int) -> PPOConfig:
    """The PPO configuration of the run (also used by scripts/rllib_throughput.py)."""
    register_env(ENV_NAME, make_env)
    lrs = {"tracker": config.tracker_lr, "target": config.target_lr}
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config={"setup": config.setup, "options": config.env_options()})
        # sample_timeout_s=None: RLlib drops the samples of runners slower than 60 s and skips the
        # update, which a busy machine with 1000-step episodes does reach
        .env_runners(num_env_runners=num_env_runners, num_envs_per_env_runner=config.num_envs_per_env_runner,
                     rollout_fragment_length="auto", num_cpus_per_env_runner=1, sample_timeout_s=None)
        .learners(num_learners=0)  # the learner is this process
        .training(train_batch_size_per_learner=config.train_batch_size, minibatch_size=config.minibatch_size,
                  num_epochs=config.num_epochs, gamma=config.gamma, lambda_=config.gae_lambda,
                  clip_param=config.clip_param, entropy_coeff=config.entropy_coeff)
        .multi_agent(
            policies=set(POLICIES), policy_mapping_fn=policy_of, policies_to_train=list(POLICIES),
            algorithm_config_overrides_per_module={p: PPOConfig.overrides(lr=lrs[p]) for p in POLICIES},
        )
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={
            p: RLModuleSpec(module_class=PaperRLModule, model_config=model_config(config, p)) for p in POLICIES}))
        .callbacks(TrackingMetrics)
        .debugging(seed=config.seed)
    )


def init_ray(address: str | None, num_env_runners: int) -> None:
    """Join ``address``, or start a private local Ray (``address="local"``: never a cluster
    that happens to run on this machine). Env runners need one CPU each: locally, Ray is
    told of at least as many CPUs, so more runners than cores share them instead of waiting."""
    # torch's OpenMP threads spin between ops unless told not to, and starve the simulator
    # in the same process (docs/marl.md); Ray starts its workers with OMP_NUM_THREADS=1
    runtime_env = {"env_vars": {"OMP_WAIT_POLICY": "PASSIVE"}}
    if address:
        ray.init(address=address, runtime_env=runtime_env)
    else:
        ray.init(address="local", num_cpus=max(os.cpu_count() or 1, num_env_runners + 1), include_dashboard=False,
                 runtime_env=runtime_env)


# ---------------------------------------------------------------------------- outputs
def progress_row(result: dict, wall_s: float, env_steps_per_s: float) -> dict[str, Any]:
    """One progress.csv row from an ``algo.train()`` result."""
    runners, learners = result.get("env_runners", {}), result.get("learners", {})
    returns = runners.get("module_episode_returns_mean", {})
    row: dict[str, Any] = {
        "iteration": result["training_iteration"], "env_steps": runners.get("num_env_steps_sampled_lifetime"),
        "episodes": runners.get("num_episodes_lifetime"), "wall_s": round(wall_s, 1),
        "env_steps_per_s": round(env_steps_per_s, 1), "episode_len_mean": runners.get("episode_len_mean"),
        "tracker_return_mean": returns.get("tracker"), "target_return_mean": returns.get("target"),
        "lost_rate": runners.get("lost"), "distance_error_m": runners.get("distance_error_m"),
    }
    for policy in POLICIES:
        stats = learners.get(policy, {})
        row[f"{policy}_policy_loss"] = stats.get("policy_loss")
        row[f"{policy}_vf_loss"] = stats.get("vf_loss")
        row[f"{policy}_entropy"] = stats.get("entropy")
    return {k: (float(v) if isinstance(v, (np.floating, np.integer)) else v) for k, v in row.items()}


class ProgressLog:
    """progress.csv and TensorBoard scalars, one row per iteration; on resume the rows
    after the checkpoint's iteration are dropped (they are trained again)."""

    def __init__(self, out: Path, start_iteration: int) -> None:
        self.path = out / "progress.csv"
        rows = []
        if self.path.is_file() and start_iteration > 0:
            with self.path.open() as f:
                rows = [r for r in csv.DictReader(f) if int(r["iteration"]) <= start_iteration]
        with self.path.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=PROGRESS_COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
        self.wall_offset = float(rows[-1]["wall_s"]) if rows else 0.0  # wall_s counts over resumes
        self.writer = SummaryWriter(str(out / "tb"), purge_step=start_iteration + 1 if start_iteration else None)

    def add(self, row: dict[str, Any]) -> None:
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=PROGRESS_COLUMNS, extrasaction="ignore").writerow(row)
        for key, value in row.items():
            if key != "iteration" and isinstance(value, (int, float)) and value is not None:
                self.writer.add_scalar(key, value, row["iteration"])
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()


def export_policies(algo, config: RLlibConfig, out: Path, iteration: int, env_steps: int | None) -> dict[str, Path]:
    """The learner's weights of both policies as torch exports (``out/export/<run>_<policy>``):
    ``policy.pt`` + ``config.json`` with the env config, so eval rebuilds the same env."""
    env = setups.make_parallel_env(config.setup, **config.env_options())  # spaces only: no scene is built
    weights = algo.learner_group.get_weights(module_ids=list(POLICIES))
    common = {"setup": config.setup, "env": env.config.to_dict(),
              "train": {**config.to_dict(), "trainer": "train.rllib", "frame_stack": 1},
              "iteration": iteration, "env_steps": env_steps, "versions": package_versions(),
              "ray": ray.__version__, "commit": git_commit()}
    folders = {}
    for policy, agent in (("tracker", TRACKER), ("target", TARGET)):
        network = ActorCritic(NetworkSpec.for_spaces(env.observation_space(agent), env.action_space(agent),
                                                     **NETWORKS[policy]))
        state = {k.removeprefix("net."): torch.from_numpy(np.asarray(v)) for k, v in weights[policy].items()}
        network.load_state_dict(state)
        extra = {"role": policy}
        # what eval's target loader gives the env (pz_activetrack.policies.targets.target_env_kwargs)
        if policy == "target":
            extra["target_env"] = {"target_max_wheel_fraction": config.target_max_wheel_fraction}
            if "target_observation" in config.env_options():
                extra["target_env"]["target_observation"] = config.env_options()["target_observation"]
        folders[policy] = save_export(out / "export" / f"{out.name}_{policy}", network, {**common, **extra})
    env.close()
    return folders


def save_checkpoint(algo, out: Path) -> Path:
    """``algo.save_to_path`` into a fresh folder, then swapped in: a run killed while
    saving keeps its previous checkpoint."""
    final, fresh = out / "checkpoint", out / "checkpoint.new"
    shutil.rmtree(fresh, ignore_errors=True)
    algo.save_to_path(str(fresh.resolve()))
    old = out / "checkpoint.old"
    shutil.rmtree(old, ignore_errors=True)
    if final.exists():
        final.rename(old)
    fresh.rename(final)
    shutil.rmtree(old, ignore_errors=True)
    return final


# ---------------------------------------------------------------------------- the run
def resolve(command: RLlibCommand, iterations_given: bool) -> tuple[RLlibConfig, Path]:
    """The run's config: the command's, or on --resume the saved one (with --iterations)."""
    out = command.output()
    if not command.resume:
        return command.config, out
    saved_path = out / "config.json"
    if not (saved_path.is_file() and (out / "checkpoint").is_dir()):
        raise RunNotFoundError(f"--resume: {out} has no config.json and checkpoint/ of a python -m train.rllib run")
    saved = RLlibConfig.from_dict(json.loads(saved_path.read_text())["train"])
    if iterations_given:
        saved = dataclasses.replace(saved, iterations=command.config.iterations)
    return saved, out


def train(config: RLlibConfig, out: Path, num_env_runners: int, address: str | None, resume: bool,
          progress: bool = True) -> dict[str, Path]:
    """Run (or continue) the training; returns the export folders."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps({"train": config.to_dict(), "trainer": "train.rllib",
                                                 "versions": package_versions(), "ray": ray.__version__,
                                                 "commit": git_commit()}, indent=2) + "\n")
    init_ray(address, num_env_runners)
    try:
        algo = build_config(config, num_env_runners).build_algo()
        if resume:
            algo.restore_from_path(str((out / "checkpoint").resolve()))
            # restore_from_path sends the weights to remote env runners without waiting (RLlib 2.61), and
            # they did not arrive: the first iteration then sampled with fresh weights. Send them again, waiting.
            algo.env_runner_group.sync_weights(from_worker_or_learner_group=algo.learner_group, inference_only=True,
                                               timeout_seconds=300.0)
        log = ProgressLog(out, algo.iteration)
        start = time.perf_counter()
        env_steps = None
        exports: dict[str, Path] = {}
        while algo.iteration < config.iterations:
            t0 = time.perf_counter()
            before = env_steps
            result = algo.train()
            env_steps = result.get("env_runners", {}).get("num_env_steps_sampled_lifetime")
            dt = time.perf_counter() - t0
            sampled = (env_steps or 0) - (before or 0) if before is not None else config.train_batch_size
            row = progress_row(result, log.wall_offset + time.perf_counter() - start, sampled / dt)
            log.add(row)
            if progress:
                print(f"[{algo.iteration}/{config.iterations}] env steps {row['env_steps']} | episode length "
                      f"{_fmt(row['episode_len_mean'])} | return tracker {_fmt(row['tracker_return_mean'])} "
                      f"target {_fmt(row['target_return_mean'])} | lost {_fmt(row['lost_rate'])} | "
                      f"{row['env_steps_per_s']} env steps/s | {dt:.0f} s", flush=True)
            if algo.iteration % config.checkpoint_every == 0 or algo.iteration >= config.iterations:
                save_checkpoint(algo, out)
                exports = export_policies(algo, config, out, algo.iteration, env_steps)
        if not exports:  # resumed at or past the budget: export what the checkpoint holds
            exports = export_policies(algo, config, out, algo.iteration, env_steps)
        log.close()
        algo.stop()
    finally:
        ray.shutdown()
    return exports


def _fmt(value: Any) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.3g}"


def main(argv: list[str] | None = None) -> int:
    def body(args: list[str]) -> int:
        command = parse(tyro.conf.OmitArgPrefixes[RLlibCommand], args, PROG)
        if command.num_env_runners < 0:
            raise ConfigError(f"--num-env-runners must be >= 0, got {command.num_env_runners}")
        config, out = resolve(command, any(a.startswith("--iterations") for a in args))
        config = resolve_init_tracker(config)
        exports = train(config, out, command.num_env_runners, command.address, command.resume, command.progress)
        for policy, folder in exports.items():
            print(f"{policy}: {folder}")
        return 0

    return run_main(PROG, body, argv)


if __name__ == "__main__":
    sys.exit(main())

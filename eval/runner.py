"""Run trackers against targets on fixed seeds, in one or several processes.

A tracker is named by a spec:

* a folder written by ``python -m train`` / ``python -m experiments.ship`` (``model.zip`` +
  ``config.json``), or a ``model.zip`` beside its ``config.json``: the learned tracker,
  in the env configuration it was trained with (action type, reward, frame stacking);
* a torch export (``policy.pt`` + ``config.json``, :mod:`pz_activetrack.policies.torch_policy`,
  e.g. the tracker of ``python -m train.rllib``), its folder or its ``policy.pt``: the
  same, run by :class:`pz_activetrack.policies.torch_policy.TorchPolicy`;
* ``"random"``, ``"privileged"``, ``"passive"``, ``"csrt"`` or ``"kcf"``: the baselines of
  :mod:`eval.baselines` (the last two: OpenCV's CSRT and KCF visual trackers, initialised
  from the first frame's ground-truth box), with ``action_type`` chosen by the caller.

The target is the setup's own scripted policy unless ``target`` names another
(:mod:`pz_activetrack.policies.targets`: a scripted policy by name, ``module:Class``, or a saved model).

Episode ``i`` uses seed ``seed_start + i`` for the env, the tracker and the target,
whatever the number of processes: each worker builds its env once, episodes are dealt
out one seed at a time and the results put back in seed order, so the aggregate does
not depend on ``processes`` (tested). Workers are started with ``spawn`` (a forked child
of a process that already rendered would hang in Vulkan).
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pz_activetrack.config import EnvConfig
from pz_activetrack.envs.setups import make_tracker_parallel_env
from pz_activetrack.exceptions import CheckpointError, ConfigError, RunNotFoundError
from pz_activetrack.policies.export_files import TORCH_EXPORT_FILE
from pz_activetrack.policies.targets import make_target, target_env_kwargs, target_label
from pz_activetrack.tools.cli import progress_bar
from pz_activetrack.tools.runs import model_path, run_config, train_config

from .baselines import VISUAL_ALGORITHMS, PassiveTracker, PrivilegedBaseline, RandomTracker, VisualTracker
from .metrics import EpisodeRecorder, aggregate

EVAL_SEED_START = 1_000_000  # evaluation seeds: disjoint from training (0, 1, ...) and validation
VALIDATION_SEED_START = 500_000  # the gamma sweep's validation seeds
BASELINES = ("random", "privileged", "passive", *VISUAL_ALGORITHMS)


# EnvConfig fields that belong to the task an evaluation poses (the setup's world and
# episode length, the target's limits and reward, rendering), not to the tracker.
TASK_FIELDS = ("world", "max_cycles", "target_max_wheel_fraction", "target_reward", "target_reward_scale",
               "target_observation", "render_mode", "render_size_px")


def tracker_env_kwargs(spec: str, action_type: str = "discrete") -> tuple[dict, int]:
    """Env keyword arguments and frame stack a tracker needs: for a learned tracker, every
    field of the env config saved with it (``config.json["env"]``: action space, reward,
    camera, robot, lost rule) except the task's (:data:`TASK_FIELDS`), so that a later
    change of a default does not change what the tracker sees or does."""
    if spec in BASELINES:
        return {"action_type": action_type}, 1
    model = learned_tracker_model(spec)
    saved = run_config(model)
    if "env" not in saved:
        raise ConfigError(f"{model.parent / 'config.json'} has no 'env' part: it was not written by python -m train")
    try:
        env = EnvConfig.from_dict(saved["env"])
    except ConfigError as exc:
        raise ConfigError(f"{model.parent / 'config.json'}: its env config cannot be honoured by this version of "
                          f"pz-activetrack ({exc}); evaluate it with the version that trained it") from exc
    kwargs = {f.name: getattr(env, f.name) for f in dataclasses.fields(env) if f.name not in TASK_FIELDS}
    return kwargs, int(saved["train"].get("frame_stack", 1))


def learned_tracker_model(spec: str) -> Path:
    """The ``model.zip`` of a learned tracker spec (a folder or the zip)."""
    try:
        return model_path(spec)
    except FileNotFoundError as exc:
        raise RunNotFoundError(f"tracker {spec!r} is neither a baseline {BASELINES} nor a run: {exc}") from None


def training_setup(spec: str) -> str:
    """The setup a learned tracker was trained on (``setup1`` for the baselines)."""
    if spec in BASELINES:
        return "setup1"
    return train_config(learned_tracker_model(spec)).get("setup", "setup1")


class _LearnedTracker:
    uses_info = False

    def __init__(self, spec: str) -> None:
        # optional dependency: the train extra (torch, Stable-Baselines3); the baselines need none of it
        from pz_activetrack.policies.portable_inference import PortableActor
        from train.ppo import TrackerPPO

        path = learned_tracker_model(spec)
        try:
            self.model = TrackerPPO.load(path, device="cpu")
        except Exception as exc:  # SB3 raises many kinds on a corrupt zip
            raise CheckpointError(f"{path} is not a readable tracker checkpoint ({type(exc).__name__}: {exc}); "
                                  "retrain it or restore it from trackers/") from exc
        self.actor = PortableActor(self.model.policy)  # the same actions on every CPU

    def reset(self, seed=None) -> None:
        pass

    def act(self, observation):
        return self.actor.act(observation)


def make_tracker(spec: str, env):
    """The tracker policy of ``spec`` for ``env`` (a tracker-only ParallelEnv)."""
    config = env.unwrapped.config
    if spec == "random":
        return RandomTracker(env.action_space("tracker_0"))
    if spec == "privileged":
        return PrivilegedBaseline(config)
    if spec == "passive":
        return PassiveTracker(config)
    if spec in VISUAL_ALGORITHMS:
        return VisualTracker(config, spec)
    if learned_tracker_model(spec).name == TORCH_EXPORT_FILE:
        # optional dependency: the train extra (torch)
        from pz_activetrack.policies.torch_policy import TorchPolicy

        policy = TorchPolicy(learned_tracker_model(spec))
        policy.uses_info = False  # it acts on the image alone
        return policy
    return _LearnedTracker(spec)


@dataclass
class Trace:
    """Per-step record of one episode, for plots and videos (positions in metres, world frame)."""

    tracker_xy: list = field(default_factory=list)
    target_xy: list = field(default_factory=list)
    distance_m: list = field(default_factory=list)
    distance_error_m: list = field(default_factory=list)
    angle_error_rad: list = field(default_factory=list)
    lost_step: int | None = None  # the step at which the target was lost, if it was

    def record(self, env, info: dict) -> None:
        world = env.unwrapped._world
        self.tracker_xy.append(world.robots["tracker_0"].pose2d()[:2])
        self.target_xy.append(world.robots["target_0"].pose2d()[:2])
        self.distance_m.append(float(info["distance_m"]))
        self.distance_error_m.append(float(info["distance_error"]))
        self.angle_error_rad.append(float(info["angle_error"]))

    def as_dict(self) -> dict:
        return {k: (np.asarray(v).tolist() if isinstance(v, list) else v) for k, v in self.__dict__.items()}


class EpisodeRunner:
    """One env (tracker-only) with its tracker policy and target, reused across episodes."""

    def __init__(self, tracker: str, setup: str, action_type: str = "discrete", env_overrides: dict | None = None,
                 target: str | None = None, render_mode: str | None = None) -> None:
        kwargs, frame_stack = tracker_env_kwargs(tracker, action_type)
        kwargs.update(target_env_kwargs(target))
        kwargs.update(env_overrides or {})
        if render_mode is not None:
            kwargs["render_mode"] = render_mode
        self.target_policy = make_target(target)  # None: the setup's own (kept, so a search can retune it)
        self.env = make_tracker_parallel_env(setup, kwargs, frame_stack, target_policy=self.target_policy)
        self.policy = make_tracker(tracker, self.env)
        self.max_cycles = self.env.unwrapped.config.max_cycles

    def run(self, seed: int, trace: Trace | None = None, on_step=None) -> dict:
        """Metrics of the episode of ``seed``; fills ``trace`` and calls
        ``on_step(env, observation, info)`` after the reset and after every step, if given.
        A policy with ``uses_first_frame_box`` gets the target's ground-truth box of the
        first image, and only that one, through ``start(observation, bbox)``."""
        env, policy = self.env, self.policy
        observations, infos = env.reset(seed=seed)
        policy.reset(seed)
        if getattr(policy, "uses_first_frame_box", False):
            policy.start(observations["tracker_0"], env.unwrapped.target_bbox_px())
        recorder = EpisodeRecorder()
        if on_step is not None:
            on_step(env, observations["tracker_0"], infos["tracker_0"])
        while env.agents:
            obs, info = observations["tracker_0"], infos["tracker_0"]
            action = policy.act(obs, info) if policy.uses_info else policy.act(obs)
            observations, rewards, terminations, _, infos = env.step({"tracker_0": action})
            info = infos["tracker_0"]
            recorder.record(info, rewards["tracker_0"], terminations["tracker_0"])
            if trace is not None:
                trace.record(env, info)
                if terminations["tracker_0"]:
                    trace.lost_step = len(trace.distance_m)
            if on_step is not None:
                on_step(env, observations.get("tracker_0", obs), info)
        return {"seed": seed, **recorder.metrics(self.max_cycles)}

    def close(self) -> None:
        self.env.close()


_WORKER: EpisodeRunner | None = None
_WORKER_ERROR: BaseException | None = None


def _init_worker(args) -> None:
    # An initializer that raises makes the pool start a new worker, forever: keep the error
    # (no Vulkan device, a corrupt checkpoint) and raise it from the first task instead.
    global _WORKER, _WORKER_ERROR
    try:
        _WORKER = EpisodeRunner(*args)
    except Exception as exc:
        _WORKER_ERROR = exc
    one_torch_thread()


def one_torch_thread() -> None:
    """One torch thread in this (worker) process, if it runs a learned policy: a batch of one
    frame gains nothing from more, and several workers with several threads each
    oversubscribe the cores (10x slower actions). A learned tracker or target imports torch
    when it is built (optional dependency: the train extra) and acts only after this; a
    worker that runs baselines and scripted targets alone never imports it."""
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def _run_one(seed: int) -> dict:
    if _WORKER_ERROR is not None:
        raise _WORKER_ERROR
    return _WORKER.run(seed)


def evaluate(tracker: str, setup: str, episodes: int = 100, seed_start: int = EVAL_SEED_START,
             processes: int = 1, action_type: str = "discrete", env_overrides: dict | None = None,
             target: str | None = None, progress: bool = False) -> dict:
    """Aggregate metrics (with 95 % CIs) and the per-episode list, independent of ``processes``."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    seeds = [seed_start + i for i in range(episodes)]
    bar = progress_bar(total=episodes, desc=f"{Path(tracker).name} on {setup}", unit="ep", enabled=progress,
                       leave=False)
    if processes <= 1:
        runner = EpisodeRunner(tracker, setup, action_type, env_overrides, target)
        per_episode = []
        try:
            for seed in seeds:
                per_episode.append(runner.run(seed))
                bar.update()
        finally:
            runner.close()
    else:
        context = multiprocessing.get_context("spawn")
        args = (tracker, setup, action_type, env_overrides, target)
        with context.Pool(min(processes, episodes), initializer=_init_worker, initargs=(args,)) as pool:
            per_episode = []
            for result in pool.imap_unordered(_run_one, seeds):
                per_episode.append(result)
                bar.update()
        per_episode.sort(key=lambda e: e["seed"])
    bar.close()
    return {"tracker": tracker, "setup": setup, "target": target_label(target), "seed_start": seed_start,
            **aggregate(per_episode), "per_episode": per_episode}


def evaluate_run(run: str | Path, episodes: int = 100, seed_start: int = EVAL_SEED_START,
                 setup: str | None = None, processes: int = 1) -> dict:
    """Aggregate metrics of a run's (or shipped tracker's) model without the per-episode
    list, on its training setup unless ``setup`` is given."""
    result = evaluate(str(run), setup or training_setup(str(run)), episodes, seed_start, processes)
    result.pop("per_episode")
    return {**result, "run": str(run), "episodes": episodes}

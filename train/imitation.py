"""Imitation of the privileged expert: behaviour cloning and DAgger (Ross, Gordon and
Bagnell, AISTATS 2011) with the paper's CNN. ``python -m train.imitation --help``.

The expert is :class:`pz_activetrack.policies.controllers.PrivilegedTracker`, a PI controller on
the true distance and bearing of the target (``info["distance_m"]``, ``info["bearing_rad"]``):
state a camera-only tracker does not have. The learner is the actor of
:class:`train.network.TrackerPolicy` in a :class:`train.ppo.TrackerPPO`, started from the
weights of a shipped PPO tracker (``--init-from``, default the setup-1 TD tracker of the same
action type, as the PPO fine-tuning ``trackers/crowd_discrete_td`` starts), so the two
fine-tunings compare from the same start.

Round ``i`` (of ``iterations``):

1. plays whole episodes of the setup until at least ``steps_per_iteration`` env steps are
   collected; at every step the expert labels the state (its action for the true geometry)
   and the executed action is the expert's with probability ``beta_i = beta0 * beta_decay**i``,
   else the learner's (its arg-max, or its tanh mean for continuous actions: the action
   evaluation takes). With the defaults (``beta0=1``, ``beta_decay=0``) round 0 is behaviour
   cloning on expert rollouts and every later round is played by the learner alone;
   ``--beta-decay 1`` is behaviour cloning throughout;
2. adds the round's camera images (uint8) and expert labels to the aggregate dataset;
3. trains the actor for ``epochs`` passes over the whole aggregate in shuffled minibatches:
   cross-entropy between the action logits and the expert's discrete action (its wheel
   fractions rounded to the nearest speed levels,
   :func:`pz_activetrack.policies.controllers.wheel_fractions_to_action`), or the mean
   squared error between the deterministic continuous action and the expert's fractions.
   The critic is not trained (PPO fine-tuning of the result trains it from scratch).

Memory: the aggregate lives in RAM, 64x64x3 bytes = 12 KB per sample; the default
100,000 env steps (the PPO fine-tuning's budget) hold 1.2 GB. One array of the largest
size the run can reach is reserved up front and filled round by round (pages are
committed as they are written), so the aggregate is never copied.

Output folder (the layout of :mod:`train.run`, so ``python -m eval run --tracker OUT``,
``eval.runner.EpisodeRunner`` and ``python -m experiments.ship`` take it as any tracker)::

    OUT/config.json                  "train" (a TrainConfig), "env", "imitation" (these settings
                                     and the env steps used), "result"
    OUT/model.zip                    the learner after the last round (TrackerPPO)
    OUT/rounds.csv                   one row per round (see ROUND_COLUMNS)
    OUT/episodes.csv                 one row per episode played, as python -m train writes it
    OUT/learning_curve.png           episode length and distance error over the episodes
    OUT/imitation/round_NNN.npz      round NNN's samples: images (N, 64, 64, 3) uint8, labels
    OUT/imitation/round_NNN.zip      the learner after round NNN (the latest only)
    OUT/imitation/state.json         rounds done, counters, rows: written last in a round

Every file is written atomically, and ``state.json`` last: a run stopped at any moment
continues from its last finished round when the same command is run again (with more
``--iterations``, it goes on to them).

Seeds: episode ``j`` of a run resets the env with ``seed + j`` (default
:data:`IMITATION_SEED_START`, in the training range 0-499999 of
``eval.protocol.RESERVED_SEED_RANGES``, where its use is recorded); the DAgger draws and
the minibatch order of round ``i`` come from generators seeded with ``(seed, i)``.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
import tyro
from gymnasium import spaces
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.vec_env import DummyVecEnv

from pz_activetrack.envs.setups import SETUPS, env_kwargs, make_tracker_parallel_env
from pz_activetrack.exceptions import ConfigError, RunExistsError, RunNotFoundError
from pz_activetrack.policies.controllers import PrivilegedTracker, wheel_fractions_to_action
from pz_activetrack.policies.targets import make_target, target_env_kwargs
from pz_activetrack.tools import home
from pz_activetrack.tools.atomic import atomic_output, write_json_atomic, write_text_atomic
from pz_activetrack.tools.cli import (
    OutputOptions,
    check_writable,
    info,
    parse,
    progress_bar,
    removed_if_unused,
    run_main,
)
from pz_activetrack.tools.runs import load_model, model_path, save_model_atomic

from .config import ActionTypeName, RewardName, SetupName, TrainConfig
from .network import TrackerPolicy
from .plots import plot_learning_curve
from .ppo import TrackerPPO
from .run import _load_weights, build_model, resolve_device, seed_everything, write_config

PROG = "python -m train.imitation"
IMITATION_SEED_START = 300_000  # episode j resets with seed + j; in the training range, clear of other commands
TRAINING_SEED_STOP = 500_000  # eval.runner.VALIDATION_SEED_START: the validation seeds start there
AUTO_INIT = "auto"  # --init-from: the shipped setup-1 TD tracker of the run's action type
STATE_DIR = "imitation"
STATE_FILE = "state.json"
EVAL_BATCH = 256  # samples per forward pass when the loss is measured without gradients
TRACKER = "tracker_0"
ROUND_COLUMNS = (
    "round",  # 0, 1, ...
    "beta",  # probability that the expert's action was executed at a step of the DAgger round
    "env_steps",  # env steps collected by the run so far (the DAgger round included)
    "episodes",  # episodes of the DAgger round (whole episodes)
    "samples",  # size of the aggregate dataset after the DAgger round
    "learner_share",  # fraction of the DAgger round's steps that executed the learner's action
    "lost_rate",  # fraction of the DAgger round's episodes that ended with the target lost
    "mean_distance_error_m",  # mean |d - safe distance| over the DAgger round's steps
    "agreement",  # fraction of the DAgger round's states where the learner, before that round's training, chose
                  # the expert's discrete action (empty for continuous actions)
    "loss_new",  # the imitation loss of the learner before the DAgger round's training, on that round's samples
    "train_loss",  # mean imitation loss over the last epoch of the DAgger round's training
    "wall_s",  # seconds the DAgger round took (collection and training)
)
EPISODE_COLUMNS = ("episode", "timesteps", "length", "return", "mean_distance_error_m", "mean_angle_error_rad",
                   "lost")  # as train.run.TrainingMonitor writes them


@dataclass(frozen=True)
class ImitationConfig:
    """Behaviour cloning and DAgger of the privileged expert with the paper's CNN."""

    setup: SetupName = "crowd_train"
    """setup whose episodes are played (one tracker, one target)"""
    action_type: ActionTypeName = "discrete"
    """learner's action space: (2k+1)^2 discrete wheel-speed pairs (cross-entropy on the expert's nearest pair)
    or 2 continuous wheel speeds (mean squared error on the expert's)"""
    reward: RewardName = "td"
    """the env's tracker reward, as in the PPO tracker it is compared with: it is recorded in episodes.csv and
    config.json and plays no part in the imitation"""
    init_from: str | None = AUTO_INIT
    """weights the learner starts from: a tracker model.zip, run folder or shipped tracker name; auto: the shipped
    setup1_<action type>_td (as the PPO fine-tuning trackers/crowd_discrete_td starts); None: random weights"""
    iterations: int = 10
    """DAgger rounds (collect, aggregate, train); a rerun with more continues the run"""
    steps_per_iteration: int = 10_000
    """env steps collected per round, at least: whole episodes, the last one played to its end"""
    beta0: float = 1.0
    """probability of executing the expert's action in round 0 (1: round 0 is behaviour cloning)"""
    beta_decay: float = 0.0
    """beta of round i is beta0 * beta_decay**i (0: the learner alone from round 1 on, the common DAgger choice;
    1: behaviour cloning in every round)"""
    epochs: int = 4
    """passes over the whole aggregate after each round"""
    batch_size: int = 64
    """minibatch size [paper: PPO's 64]"""
    lr: float = 3e-4
    """Adam learning rate of the actor (Adam's usual rate for supervised learning; PPO's is 1e-4)"""
    seed: int = IMITATION_SEED_START
    """episode j resets the env with seed + j (training range 0-499999); seeds torch, NumPy, the DAgger draws"""
    device: str = "auto"
    """torch device: auto (CUDA when available, else CPU), cpu or cuda"""
    torch_threads: int = 1
    """torch CPU threads (0: one per core; 1 leaves the other cores to the renderer and to other runs)"""
    target: str | None = None
    """target instead of the setup's scripted one (a target spec as python -m train --target takes: a shipped
    target's name, a scripted name, mix:A,B, a saved model); its env settings (target_env) are applied"""
    expert_safe_distance_m: float | None = None
    """distance the expert follows at (None: the env's safe distance, 0.2 m [paper]); the env and its rewards
    keep theirs. Following closer shortens the sight line that an obstacle can cut (docs/adversarial.md)"""
    env_overrides: tyro.conf.Suppress[dict[str, Any]] = field(default_factory=dict)
    """EnvConfig fields that differ from the setup's (not on the command line; tests shorten episodes)"""

    def __post_init__(self) -> None:
        def need(ok: bool, message: str) -> None:
            if not ok:
                raise ConfigError(message)

        need(self.setup in SETUPS, f"setup must be one of {sorted(SETUPS)}, got {self.setup!r}")
        need(self.action_type in ("discrete", "continuous"),
             f"action_type must be discrete or continuous, got {self.action_type!r}")
        for name in ("iterations", "steps_per_iteration", "epochs", "batch_size"):
            value = getattr(self, name)
            need(isinstance(value, int) and not isinstance(value, bool) and value >= 1,
                 f"{name} must be an int >= 1, got {value!r}")
        for name in ("beta0", "beta_decay"):
            value = getattr(self, name)
            need(isinstance(value, (int, float)) and 0.0 <= value <= 1.0, f"{name} must be in [0, 1], got {value!r}")
        need(isinstance(self.lr, (int, float)) and math.isfinite(self.lr) and self.lr > 0,
             f"lr must be > 0, got {self.lr!r}")
        need(isinstance(self.seed, int) and 0 <= self.seed < TRAINING_SEED_STOP,
             f"seed must be in the training seed range [0, {TRAINING_SEED_STOP}), got {self.seed!r}")
        need(self.torch_threads >= 0, f"torch_threads must be >= 0, got {self.torch_threads}")
        need(self.expert_safe_distance_m is None or (isinstance(self.expert_safe_distance_m, (int, float))
                                                     and self.expert_safe_distance_m > 0),
             f"expert_safe_distance_m must be None or > 0 (m), got {self.expert_safe_distance_m!r}")
        need(self.init_from is None or bool(self.init_from), "init_from must name a tracker, auto or None")
        need(env_kwargs(self.setup, **self.env_overrides).get("n_trackers", 1) == 1,
             f"setup {self.setup!r} has a team of trackers; imitation follows one tracker")

    def beta(self, round_index: int) -> float:
        """Probability that round ``round_index`` executes the expert's action at a step."""
        return float(self.beta0 * self.beta_decay**round_index)

    def init_spec(self) -> str | None:
        """The tracker whose weights start the learner, ``auto`` resolved (None: random weights)."""
        if self.init_from is None or self.init_from == "None":
            return None
        spec = f"setup1_{self.action_type}_td" if self.init_from == AUTO_INIT else self.init_from
        try:
            path = model_path(home.resolve_tracker(spec)).resolve()
        except RunNotFoundError as exc:
            raise RunNotFoundError(f"--init-from {self.init_from}: {exc}") from None
        return str(path.relative_to(Path.cwd())) if path.is_relative_to(Path.cwd()) else str(path)

    def train_config(self) -> TrainConfig:
        """The ``"train"`` part of config.json: what evaluation and shipping read from it
        (setup, action type, reward, frame stack, env overrides, the weights it started from)."""
        return TrainConfig(setup=self.setup, action_type=self.action_type, reward=self.reward,
                           timesteps=self.iterations * self.steps_per_iteration, seed=self.seed,
                           batch_size=self.batch_size, n_epochs=self.epochs, actor_lr=self.lr, device=self.device,
                           torch_threads=self.torch_threads, cnn_precision="float32",
                           env_overrides=dict(self.env_overrides), init_from=self.init_spec(),
                           target=home.resolve_target(self.target)).resolved()

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ImitationConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ConfigError(f"unknown ImitationConfig field(s) {unknown}")
        return cls(**data)


class _SpacesOnly(gym.Env):
    """An env that only has the tracker's spaces: :class:`TrackerPPO` is built from a vector env,
    and its policy then sees the spaces the PPO pipeline gives it (the image transposed to
    channel-first by SB3); nothing steps it."""

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Space) -> None:
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed=None, options=None):
        raise NotImplementedError("a spaces-only env is not played")

    def step(self, action):
        raise NotImplementedError("a spaces-only env is not played")


def build_learner(cfg: ImitationConfig, tc: TrainConfig, observation_space, action_space) -> TrackerPPO:
    """A :class:`TrackerPPO` with the paper's network for these spaces, from ``--init-from``'s weights."""
    venv = DummyVecEnv([lambda: _SpacesOnly(observation_space, action_space)])
    model = build_model(tc, venv, tensorboard_log=None)
    if tc.init_from:
        _load_weights(model, tc.init_from)
    return model


def actor_output(policy: TrackerPolicy, images: np.ndarray | th.Tensor) -> th.Tensor:
    """The actor's last layer for a batch of HWC uint8 images (scaled to [0, 1] as SB3 does): the
    action logits (discrete), or the deterministic action in [-1, 1] (continuous: tanh of the mean,
    the action evaluation takes)."""
    obs = th.as_tensor(images, device=policy.device).permute(0, 3, 1, 2)
    features = policy.pi_features_extractor(preprocess_obs(obs, policy.observation_space, policy.normalize_images))
    out = policy.action_net(policy.mlp_extractor.forward_actor(features))
    if isinstance(policy.action_space, spaces.Box) and policy.squashes_samples:
        out = th.tanh(out)  # squash="mean" policies end in their own tanh layer
    return out


def imitation_loss(policy: TrackerPolicy, images: np.ndarray, labels: np.ndarray) -> th.Tensor:
    """Mean cross-entropy against the expert's discrete actions, or mean squared error against
    its continuous ones."""
    out = actor_output(policy, images)
    target = th.as_tensor(labels, device=policy.device)
    if isinstance(policy.action_space, spaces.Discrete):
        return th.nn.functional.cross_entropy(out, target.long())
    return th.nn.functional.mse_loss(out, target.float())


def learner_actions(policy: TrackerPolicy, images: np.ndarray) -> np.ndarray:
    """The learner's deterministic actions for a batch of images (arg-max, or tanh of the mean)."""
    with th.no_grad():
        out = actor_output(policy, images)
    if isinstance(policy.action_space, spaces.Discrete):
        return out.argmax(dim=1).cpu().numpy()
    return out.cpu().numpy().astype(np.float32)


def measure(policy: TrackerPolicy, images: np.ndarray, labels: np.ndarray) -> tuple[float, float | None]:
    """(mean imitation loss, agreement with the expert's discrete actions or None) without training."""
    policy.set_training_mode(False)
    total, agree = 0.0, 0
    discrete = isinstance(policy.action_space, spaces.Discrete)
    with th.no_grad():
        for start in range(0, len(images), EVAL_BATCH):
            batch, batch_labels = images[start:start + EVAL_BATCH], labels[start:start + EVAL_BATCH]
            total += float(imitation_loss(policy, batch, batch_labels)) * len(batch)
            if discrete:
                agree += int((learner_actions(policy, batch) == batch_labels).sum())
    n = max(len(images), 1)
    return total / n, (agree / n if discrete else None)


def fit(policy: TrackerPolicy, images: np.ndarray, labels: np.ndarray, epochs: int, batch_size: int,
        rng: np.random.Generator) -> float:
    """``epochs`` shuffled passes of the actor over (images, labels) with the policy's optimizer
    (its actor group; the critic gets no gradient); returns the last epoch's mean loss."""
    policy.set_training_mode(True)
    optimizer = policy.optimizer
    last = 0.0
    for _ in range(epochs):
        order = rng.permutation(len(images))
        total = 0.0
        for start in range(0, len(order), batch_size):
            index = np.sort(order[start:start + batch_size])  # sorted: faster gathers from the big array
            loss = imitation_loss(policy, images[index], labels[index])
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            total += float(loss.detach()) * len(index)
        last = total / len(order)
    policy.set_training_mode(False)
    return last


def expert_label(expert: PrivilegedTracker, info: dict) -> np.ndarray | int:
    """The expert's action for the state ``info`` describes (its integrators advance)."""
    left, right = expert.wheel_fractions(info["distance_m"], info["bearing_rad"])
    return wheel_fractions_to_action(expert.config, left, right)


@dataclass
class RoundResult:
    images: np.ndarray
    labels: np.ndarray
    episodes: list[list]  # rows of EPISODE_COLUMNS, timesteps relative to the round's start
    learner_steps: int
    lost: int
    distance_error_sum: float


def collect_round(env, policy: TrackerPolicy, expert: PrivilegedTracker, beta: float, min_steps: int,
                  first_seed: int, rng: np.random.Generator, bar=None) -> RoundResult:
    """Whole episodes until at least ``min_steps`` steps (episode ``j`` resets with
    ``first_seed + j``): each step's image, the expert's label, and the executed action (the
    expert's with probability ``beta``, else the learner's)."""
    images, labels, episodes = [], [], []
    learner_steps = lost = 0
    distance_error_sum = 0.0
    while len(images) < min_steps:
        seed = first_seed + len(episodes)
        if seed >= TRAINING_SEED_STOP:
            raise ConfigError(f"episode seed {seed} leaves the training seed range [0, {TRAINING_SEED_STOP}); "
                              "start from a lower --seed or collect fewer steps")
        observations, infos = env.reset(seed=seed)
        expert.reset(seed)
        steps, ret, dist, angle, ended_lost = 0, 0.0, 0.0, 0.0, False
        while env.agents:
            image, info = observations[TRACKER], infos[TRACKER]
            label = expert_label(expert, info)
            if rng.random() < beta:
                action = label
            else:
                learner_steps += 1
                action = learner_actions(policy, image[None])[0]
                action = int(action) if np.ndim(action) == 0 else action
            images.append(np.asarray(image, np.uint8))
            labels.append(label)
            observations, rewards, terminations, _, infos = env.step({TRACKER: action})
            step_info = infos[TRACKER]
            steps += 1
            ret += float(rewards[TRACKER])
            dist += float(step_info["distance_error"])
            angle += float(step_info["angle_error"])
            ended_lost = bool(terminations[TRACKER])
            if bar is not None:
                bar.update(1)
        lost += int(ended_lost)
        distance_error_sum += dist
        episodes.append([len(episodes), len(images), steps, ret, dist / steps, angle / steps, int(ended_lost)])
    label_dtype = np.int64 if np.ndim(labels[0]) == 0 else np.float32
    return RoundResult(np.stack(images), np.asarray(labels, label_dtype), episodes, learner_steps, lost,
                       distance_error_sum)


class Aggregate:
    """The aggregate dataset: one array of the run's largest possible size, filled in order."""

    def __init__(self, capacity: int, image_shape: tuple[int, ...], label_shape: tuple[int, ...], label_dtype):
        self.images = np.empty((capacity, *image_shape), np.uint8)  # pages are committed as they are written
        self.labels = np.empty((capacity, *label_shape), label_dtype)
        self.size = 0

    def add(self, images: np.ndarray, labels: np.ndarray) -> None:
        end = self.size + len(images)
        if end > len(self.images):
            raise ValueError(f"aggregate of capacity {len(self.images)} cannot take {end} samples")
        self.images[self.size:end], self.labels[self.size:end] = images, labels
        self.size = end

    def view(self) -> tuple[np.ndarray, np.ndarray]:
        return self.images[:self.size], self.labels[:self.size]


def _round_file(out: Path, round_index: int, suffix: str) -> Path:
    return out / STATE_DIR / f"round_{round_index:03d}{suffix}"


def save_round_data(path: Path, images: np.ndarray, labels: np.ndarray) -> None:
    with atomic_output(path) as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, images=images, labels=labels)


def load_round_data(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        with np.load(path) as data:
            return data["images"], data["labels"]
    except (OSError, KeyError, ValueError) as exc:
        raise RunNotFoundError(f"{path} is missing or unreadable ({exc}); the run cannot continue: start it in "
                               "another --out") from exc


def _csv_text(columns: tuple[str, ...], rows: list[list]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows(rows)
    return buffer.getvalue()


def load_state(out: Path) -> dict | None:
    path = out / STATE_DIR / STATE_FILE
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path} is not valid JSON ({exc}); the run cannot continue: start it in another --out") \
            from exc


def _is_imitation_run(out: Path) -> bool:
    """Whether ``OUT/config.json`` was written by this module (a run stopped in its first round
    has it and no state yet: it starts again)."""
    try:
        return "imitation" in json.loads((out / "config.json").read_text())
    except (OSError, json.JSONDecodeError):
        return False


def _check_same_run(cfg: ImitationConfig, state: dict, out: Path) -> None:
    """A rerun continues a run only with its settings (more or fewer iterations aside)."""
    saved = {k: v for k, v in state["config"].items() if k != "iterations"}
    given = {k: v for k, v in json.loads(json.dumps(cfg.to_dict())).items() if k != "iterations"}
    differ = sorted(k for k in set(saved) | set(given) if saved.get(k) != given.get(k))
    if differ:
        changes = ", ".join(f"{k}: {saved.get(k)!r} -> {given.get(k)!r}" for k in differ)
        raise RunExistsError(f"{out} holds an imitation run with other settings ({changes}); rerun it with its own "
                             "settings to continue it, or choose another --out")


def imitate(cfg: ImitationConfig, out: str | Path, progress: bool = True) -> Path:
    """Run (or continue) the imitation as configured; returns ``OUT/model.zip``."""
    out = Path(out)
    state = load_state(out)
    if state is not None:
        _check_same_run(cfg, state, out)
    elif (out / "model.zip").exists() or ((out / "config.json").exists() and not _is_imitation_run(out)):
        raise RunExistsError(f"{out} already holds a run that is not an imitation run; choose another --out")
    if state is not None and state["rounds_done"] >= cfg.iterations:
        info(f"{out}: {state['rounds_done']} rounds done, nothing to add (pass more --iterations to continue)")
        return out / "model.zip"
    if cfg.torch_threads:
        th.set_num_threads(cfg.torch_threads)
    seed_everything(cfg.seed)
    tc = cfg.train_config()
    env = make_tracker_parallel_env(cfg.setup, {**tc.env_kwargs(), **target_env_kwargs(tc.target)},
                                    target_policy=make_target(tc.target))
    try:
        return _run_rounds(cfg, tc, env, out, state, progress)
    finally:
        env.close()


def _run_rounds(cfg: ImitationConfig, tc: TrainConfig, env, out: Path, state: dict | None, progress: bool) -> Path:
    env_config = env.unwrapped.config
    expert_config = env_config if cfg.expert_safe_distance_m is None else \
        dataclasses.replace(env_config, safe_distance_m=float(cfg.expert_safe_distance_m))
    expert = PrivilegedTracker(expert_config)
    device = resolve_device(cfg.device)
    if state is None:
        model = build_learner(cfg, tc, env.observation_space(TRACKER), env.action_space(TRACKER))
        state = {"config": json.loads(json.dumps(cfg.to_dict())), "init_from": tc.init_from, "rounds_done": 0,
                 "env_steps": 0, "episodes": 0, "rounds": [], "episode_rows": [], "checkpoint": None}
        _write_outputs(cfg, tc, out, state, model, final=False)
    else:
        tc = dataclasses.replace(tc, init_from=state["init_from"])  # as the run started
        model = load_model(TrackerPPO, out / state["checkpoint"], device=device)
    policy = model.policy
    max_cycles = int(env_config.max_cycles)
    image_shape = env.observation_space(TRACKER).shape
    discrete = cfg.action_type == "discrete"
    aggregate = Aggregate(cfg.iterations * (cfg.steps_per_iteration + max_cycles - 1), image_shape,
                          () if discrete else (2,), np.int64 if discrete else np.float32)
    for done in range(state["rounds_done"]):
        aggregate.add(*load_round_data(_round_file(out, done, ".npz")))
    bar = progress_bar(total=cfg.iterations * cfg.steps_per_iteration, initial=state["env_steps"], unit="step",
                       desc="imitation", enabled=progress)
    try:
        for r in range(state["rounds_done"], cfg.iterations):
            start = time.perf_counter()
            beta = cfg.beta(r)
            policy.set_training_mode(False)
            result = collect_round(env, policy, expert, beta, cfg.steps_per_iteration, cfg.seed + state["episodes"],
                                   np.random.default_rng([cfg.seed, r]), bar)
            loss_new, agreement = measure(policy, result.images, result.labels)
            save_round_data(_round_file(out, r, ".npz"), result.images, result.labels)
            aggregate.add(result.images, result.labels)
            train_loss = fit(policy, *aggregate.view(), cfg.epochs, cfg.batch_size,
                             np.random.default_rng([cfg.seed, r, 1]))
            steps = len(result.images)
            state["env_steps"] += steps
            model.num_timesteps = state["env_steps"]
            for row in result.episodes:
                state["episode_rows"].append([state["episodes"] + 1, state["env_steps"] - steps + row[1], *row[2:]])
                state["episodes"] += 1
            state["rounds"].append([
                r, beta, state["env_steps"], len(result.episodes), aggregate.size,
                round(result.learner_steps / steps, 4), round(result.lost / len(result.episodes), 4),
                round(result.distance_error_sum / steps, 5), "" if agreement is None else round(agreement, 4),
                round(loss_new, 5), round(train_loss, 5), round(time.perf_counter() - start, 1)])
            previous = state["checkpoint"]
            state["checkpoint"] = str(_round_file(out, r, ".zip").relative_to(out))
            save_model_atomic(model, out / state["checkpoint"])
            state["rounds_done"] = r + 1
            write_json_atomic(out / STATE_DIR / STATE_FILE, state)  # the round is done once this is written
            if previous and previous != state["checkpoint"]:
                (out / previous).unlink(missing_ok=True)
            _write_outputs(cfg, tc, out, state, model, final=True)
    finally:
        bar.close()
    return out / "model.zip"


def _write_outputs(cfg: ImitationConfig, tc: TrainConfig, out: Path, state: dict, model: TrackerPPO,
                   final: bool) -> None:
    """config.json (with the imitation settings and, after a round, the result), and after a
    round model.zip, rounds.csv, episodes.csv and the learning curve."""
    imitation = {"config": {**cfg.to_dict(), "iterations": max(cfg.iterations, state["rounds_done"])},
                 "method": "DAgger (Ross et al., AISTATS 2011); behaviour cloning where beta is 1",
                 "expert": "pz_activetrack.policies.controllers.PrivilegedTracker",
                 "rounds_done": state["rounds_done"], "env_steps": state["env_steps"]}
    extra: dict[str, Any] = {"imitation": imitation}
    if final:
        extra["result"] = {"episodes": state["episodes"], "timesteps": state["env_steps"]}
        save_model_atomic(model, out / "model.zip")
        write_text_atomic(out / "rounds.csv", _csv_text(ROUND_COLUMNS, state["rounds"]))
        write_text_atomic(out / "episodes.csv", _csv_text(EPISODE_COLUMNS, state["episode_rows"]))
        plot_learning_curve(out / "episodes.csv", out / "learning_curve.png", title=out.name)
    write_config(tc, out, extra=extra)


@dataclass(frozen=True)
class ImitationCommand(OutputOptions):
    """Behaviour cloning and DAgger of the privileged expert (a PI controller on the true pose) into the paper's
    CNN; writes a run folder that python -m eval and python -m experiments.ship take as any tracker. Run the same
    command again to continue a stopped run, or with more --iterations to extend it."""

    config: ImitationConfig = field(default_factory=ImitationConfig)
    out: Path | None = None
    """output folder (default runs/<setup>_<action type>_dagger)"""

    def output(self) -> Path:
        return self.out or Path("runs") / f"{self.config.setup}_{self.config.action_type}_dagger"

    def check(self) -> None:
        """The output location and the weights to start from, before any folder is made."""
        check_writable(self.output())
        self.config.init_spec()


def main(argv: list[str] | None = None) -> int:
    def body(args: list[str]) -> int:
        command = parse(tyro.conf.OmitArgPrefixes[ImitationCommand], args, PROG)
        command.check()
        out = command.output()
        # a run that fails before its first round (no Vulkan device) leaves no folder
        with removed_if_unused(out, used=lambda: (out / STATE_DIR / STATE_FILE).exists()):
            model = imitate(command.config, out)
        info(f"model: {model}")
        return 0

    return run_main(PROG, body, argv)


if __name__ == "__main__":
    sys.exit(main())

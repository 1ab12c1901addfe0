"""Train a tracker: the pipeline of :mod:`train.envs`, :class:`train.ppo.TrackerPPO`
with :class:`train.network.TrackerPolicy`, budgets, logs, checkpoints and resume.

Output folder layout::

    OUT/config.json            train config, env config, package versions, git commit
    OUT/model.zip              the final model (written atomically)
    OUT/vecnormalize.pkl       VecNormalize statistics (only with reward_normalization="vecnormalize")
    OUT/episodes.csv           one row per finished training episode
    OUT/learning_curve.png     episode length and distance error over training
    OUT/checkpoints/last.zip   the latest periodic checkpoint, and last.json its counters
    OUT/tb/                    TensorBoard logs
"""

from __future__ import annotations

import csv
import json
import random
import time
from pathlib import Path

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecNormalize

from pz_activetrack.config import EnvConfig
from pz_activetrack.envs.setups import env_kwargs
from pz_activetrack.exceptions import CheckpointError, RunExistsError, RunNotFoundError
from pz_activetrack.tools.atomic import atomic_output, write_json_atomic, write_text_atomic
from pz_activetrack.tools.cli import progress_bar
from pz_activetrack.tools.runs import git_commit, load_model, package_versions, save_model_atomic

from .config import TrainConfig
from .envs import make_vec_env
from .network import TrackerPolicy, bfloat16_is_fast, use_bfloat16
from .plots import plot_learning_curve
from .ppo import TrackerPPO


def seed_everything(seed: int) -> None:
    """Seed Python, NumPy and torch (not the env: that goes through its first reset)."""
    random.seed(seed)
    np.random.seed(seed)
    th.manual_seed(seed)


def resolve_device(device: str) -> str:
    if device == "auto":
        return "cuda" if th.cuda.is_available() else "cpu"
    return device


class TrainingMonitor(BaseCallback):
    """Per-episode statistics (length, return, mean distance and angle error) to
    TensorBoard, ``episodes.csv`` and a progress bar; stops at the episode budget;
    writes atomic checkpoints every ``checkpoint_every`` steps."""

    def __init__(self, cfg: TrainConfig, out: Path, episodes_done: int = 0, progress: bool = True) -> None:
        super().__init__()
        if cfg.timesteps is None and cfg.episodes is None:
            raise ValueError("TrainingMonitor needs a resolved budget (TrainConfig.resolved())")
        self.cfg, self.out = cfg, out
        self.episodes_done = episodes_done
        self.progress = progress
        self._bar = None
        self._sums: list[dict] = []
        self._last_checkpoint = 0
        self._csv_path = out / "episodes.csv"
        self._updates_path = out / "updates.csv"

    def _on_training_start(self) -> None:
        n = self.training_env.num_envs
        self._sums = [dict(steps=0, ret=0.0, dist=0.0, angle=0.0) for _ in range(n)]
        self._last_checkpoint = self.num_timesteps
        total = self.cfg.timesteps if self.cfg.timesteps else self.cfg.episodes
        unit = "step" if self.cfg.timesteps else "episode"
        initial = self.num_timesteps if self.cfg.timesteps else self.episodes_done
        self._bar = progress_bar(total=total, initial=initial, unit=unit, desc="train", enabled=self.progress)
        if not self._csv_path.exists():
            with open(self._csv_path, "w", newline="") as handle:
                csv.writer(handle).writerow(
                    ["episode", "timesteps", "length", "return", "mean_distance_error_m", "mean_angle_error_rad",
                     "lost"])
        if isinstance(self.model, TrackerPPO):
            if not self._updates_path.exists():
                with open(self._updates_path, "w", newline="") as handle:
                    csv.writer(handle).writerow(["timesteps", "episode_id", "samples"])
            self.model.update_log = self._log_update

    def _log_update(self, episode_ids) -> None:
        """One row per episode in an update: which episode, how many of its samples."""
        ids, counts = np.unique(episode_ids, return_counts=True)
        with open(self._updates_path, "a", newline="") as handle:
            csv.writer(handle).writerows([self.model.num_timesteps, int(i), int(c)] for i, c in zip(ids, counts,
                                                                                                    strict=True))

    def _on_step(self) -> bool:
        rewards = self.locals["rewards"]
        dones = self.locals["dones"]
        infos = self.locals["infos"]
        for i, s in enumerate(self._sums):
            if infos[i].get("left"):  # a team slot whose tracker has left (train.envs.TeamSlots)
                continue
            s["steps"] += 1
            s["ret"] += float(rewards[i])
            s["dist"] += infos[i].get("distance_error", 0.0)
            s["angle"] += infos[i].get("angle_error", 0.0)
            if dones[i]:
                self._finish_episode(s, lost=not infos[i].get("TimeLimit.truncated", False))
                self._sums[i] = dict(steps=0, ret=0.0, dist=0.0, angle=0.0)
        if self.cfg.timesteps and self._bar is not None:
            self._bar.update(self.training_env.num_envs)
        if self.num_timesteps - self._last_checkpoint >= self.cfg.checkpoint_every_steps:
            self.checkpoint()
        return self.cfg.timesteps is not None or self.episodes_done < self.cfg.episodes

    def _finish_episode(self, s: dict, lost: bool) -> None:
        self.episodes_done += 1
        row = [self.episodes_done, self.num_timesteps, s["steps"], s["ret"], s["dist"] / s["steps"],
               s["angle"] / s["steps"], int(lost)]
        with open(self._csv_path, "a", newline="") as handle:
            csv.writer(handle).writerow(row)
        self.logger.record("episode/length", s["steps"])
        self.logger.record("episode/return_raw", s["ret"])
        self.logger.record("episode/mean_distance_error_m", row[4])
        self.logger.record("episode/mean_angle_error_rad", row[5])
        self.logger.record("episode/lost", int(lost))
        self.logger.record("episode/count", self.episodes_done)
        if not self.cfg.timesteps and self._bar is not None:
            self._bar.update(1)
            self._bar.set_postfix(length=s["steps"], dist_err=f"{row[4]:.3f}")

    def checkpoint(self) -> None:
        """Atomic checkpoint of the model (and VecNormalize), with the counters."""
        folder = self.out / "checkpoints"
        save_model_atomic(self.model, folder / "last.zip")
        env = self.model.get_env()
        if isinstance(env, VecNormalize):
            _save_vecnormalize_atomic(env, folder / "vecnormalize.pkl")
        write_json_atomic(folder / "last.json", {"timesteps": self.num_timesteps, "episodes": self.episodes_done})
        self._last_checkpoint = self.num_timesteps

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _save_vecnormalize_atomic(env: VecNormalize, path: Path) -> None:
    with atomic_output(path) as tmp:
        env.save(tmp)


def _truncate_episode_log(path: Path, episodes: int) -> None:
    """Keep the header and the first ``episodes`` rows (a crash may have left more)."""
    if not path.exists():
        return
    lines = path.read_text().splitlines(keepends=True)
    write_text_atomic(path, "".join(lines[: episodes + 1]))


def build_model(cfg: TrainConfig, venv, tensorboard_log: str | None) -> TrackerPPO:
    cfg = cfg.resolved()
    model = TrackerPPO(
        TrackerPolicy, venv,
        minmax_rewards=cfg.minmax_rewards, protocol=cfg.protocol,
        learning_rate=cfg.actor_lr,  # unused for the groups (see TrackerPPO), kept for SB3
        n_steps=cfg.n_steps, batch_size=cfg.batch_size, n_epochs=cfg.n_epochs, gamma=cfg.gamma,
        gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_range, ent_coef=cfg.ent_coef, vf_coef=cfg.vf_coef,
        max_grad_norm=cfg.max_grad_norm, tensorboard_log=tensorboard_log,
        policy_kwargs={"actor_lr": cfg.actor_lr, "critic_lr": cfg.critic_lr, "squash": "sample"},
        device=resolve_device(cfg.device), verbose=0,
    )
    apply_precision(cfg, model)
    return model


def apply_precision(cfg: TrainConfig, model: TrackerPPO) -> None:
    """bfloat16 CNNs if ``cfg.cnn_precision`` asks for them (not saved with the model)."""
    if cfg.cnn_precision == "bfloat16" or (cfg.cnn_precision == "auto" and bfloat16_is_fast(model.device)):
        use_bfloat16(model.policy)


def _load_weights(model: TrackerPPO, path: str) -> None:
    """Start from the policy weights of a saved tracker (same action space and network)."""
    try:
        source = TrackerPPO.load(path, device=model.device)
    except Exception as exc:  # a missing or corrupt zip raises many kinds
        raise CheckpointError(f"init_from={path!r} is not a readable tracker checkpoint ({exc})") from exc
    if source.action_space != model.action_space:
        raise CheckpointError(f"init_from={path!r} has action space {source.action_space}, this run "
                              f"{model.action_space}: use a tracker of the same action type")
    state = source.policy.state_dict()
    if source.policy.squash == "mean" and model.policy.squashes_samples:
        # tanh on the mean (saved before the squashed Gaussian): the same linear layer is
        # the squashed Gaussian's mean, and tanh(mean) the same deterministic action
        state = {k.replace("action_net.0.", "action_net."): v for k, v in state.items()}
    model.policy.load_state_dict(state)


def write_config(cfg: TrainConfig, out: Path, extra: dict | None = None) -> None:
    env_config = EnvConfig.from_kwargs(**env_kwargs(cfg.setup, **cfg.env_kwargs()))
    data = {
        "train": cfg.to_dict(),
        "env": env_config.to_dict(),
        "setup": cfg.setup,
        "versions": package_versions(),
        "git_commit": git_commit(),
        "device": resolve_device(cfg.device),
        **(extra or {}),
    }
    write_json_atomic(out / "config.json", data)


def train(cfg: TrainConfig, out: str | Path, resume: bool = False, progress: bool = True,
          budget: dict | None = None) -> Path:
    """Train as configured; returns the path of the final model (``OUT/model.zip``).

    With ``resume``, the run continues from ``OUT/checkpoints/last.zip`` with the
    configuration it was started with (``cfg`` is ignored), except for ``budget``
    (``{"episodes": ..., "timesteps": ...}``), which may extend it.
    """
    out = Path(out)
    last = out / "checkpoints" / "last.zip"
    if resume:
        if not (out / "config.json").exists():
            raise RunNotFoundError(f"nothing to resume in {out}: no config.json (start without --resume)")
        cfg = TrainConfig.load(out / "config.json")
        if budget:  # a new budget replaces the old one (episodes or timesteps)
            cfg = TrainConfig.from_dict({**cfg.to_dict(), "episodes": None, "timesteps": None, **budget})
    elif (out / "config.json").exists() and last.exists():
        raise RunExistsError(f"{out} already holds a run; pass --resume to continue it or choose another --out")
    cfg = cfg.resolved()
    out.mkdir(parents=True, exist_ok=True)
    if cfg.torch_threads:
        th.set_num_threads(cfg.torch_threads)
    seed_everything(cfg.seed)
    venv = make_vec_env(cfg.setup, cfg.env_kwargs(), cfg.n_envs, cfg.n_cpus, cfg.seed, cfg.frame_stack, cfg.target,
                        cfg.vec_backend)
    if cfg.vecnormalize:
        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=cfg.gamma)
    episodes_done = 0
    if resume and last.exists():
        counters = json.loads((out / "checkpoints" / "last.json").read_text())
        episodes_done = counters["episodes"]
        _truncate_episode_log(out / "episodes.csv", episodes_done)  # rows written after the checkpoint
        if cfg.vecnormalize and (out / "checkpoints" / "vecnormalize.pkl").exists():
            venv = VecNormalize.load(str(out / "checkpoints" / "vecnormalize.pkl"), venv.venv)
        model = load_model(TrackerPPO, last, env=venv, device=resolve_device(cfg.device))
        apply_precision(cfg, model)
    else:
        write_config(cfg, out)
        model = build_model(cfg, venv, tensorboard_log=None)
        if cfg.init_from:
            _load_weights(model, cfg.init_from)
    model.set_logger(configure(str(out / "tb"), ["tensorboard", "csv"]))
    monitor = TrainingMonitor(cfg, out, episodes_done=episodes_done, progress=progress)
    budget = cfg.timesteps if cfg.timesteps else cfg.episodes * cfg.world_max_cycles()
    remaining = max(budget - model.num_timesteps, 1) if cfg.timesteps else budget
    steps_before = model.num_timesteps
    start = time.perf_counter()
    model.learn(total_timesteps=remaining, callback=monitor, reset_num_timesteps=not resume)
    elapsed = time.perf_counter() - start
    save_model_atomic(model, out / "model.zip")
    if isinstance(model.get_env(), VecNormalize):
        _save_vecnormalize_atomic(model.get_env(), out / "vecnormalize.pkl")
    monitor.checkpoint()
    write_config(cfg, out, extra={"result": {
        "episodes": monitor.episodes_done, "timesteps": int(model.num_timesteps),
        "wall_clock_s_this_run": round(elapsed, 1),
        "steps_this_run": int(model.num_timesteps - steps_before),
    }})
    venv.close()
    plot_learning_curve(out / "episodes.csv", out / "learning_curve.png", title=out.name)
    return out / "model.zip"

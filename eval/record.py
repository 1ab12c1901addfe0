"""Record a tracker's episodes for offline learning: what it saw, what it did, and the
ground truth of every frame. The writers of the formats (:mod:`eval.record_minari`) take
their episodes from here.

The episodes are played in :class:`RecordedTrackerEnv` (``pz_activetrack/RecordedTracker-v0``):
the tracker's Gymnasium view of the very env that :class:`eval.runner.EpisodeRunner`
builds (:func:`pz_activetrack.envs.setups.make_tracker_parallel_env`: the setup's world,
the target spec's policy and settings, a learned tracker's saved env config and frame
stack). ``pz_activetrack/Tracker-v0`` cannot stand in for it: it takes the target as a
policy *object*, which no JSON spec can hold, so a dataset could not rebuild its env
(Minari's ``recover_environment``), and it stacks no frames. Every constructor argument
here is JSON (names, numbers, dicts), so the env's ``spec`` is the recipe of the episodes.

Its infos are the tracker's infos of :mod:`pz_activetrack.envs.env` plus the ground truth
of :data:`GROUND_TRUTH` (the target's box in the image, every robot's pose, the global
state), computed in the env, so that a replay of the recovered env yields the recorded
infos too. Episode ``i`` of a recording uses seed ``seed_start + i`` for the env and the
tracker (default :data:`DATASET_SEED_START`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

import pz_activetrack
from pz_activetrack.config import EnvConfig
from pz_activetrack.envs.setups import TEAMS, get_setup, make_tracker_parallel_env
from pz_activetrack.exceptions import ActiveTrackError, ConfigError, OutputError, RunExistsError
from pz_activetrack.policies.targets import make_target, target_env_kwargs, target_label
from pz_activetrack.sim.scene import TRACKER
from pz_activetrack.tools.cli import check_writable, progress_bar, removed_if_unused
from pz_activetrack.tools.runs import git_commit

from .protocol import DATASET_SEED_START, RESERVED_SEED_RANGES, SeedRange
from .runner import EVAL_SEED_START, make_tracker, tracker_env_kwargs

ENV_ID = "pz_activetrack/RecordedTracker-v0"
EVALUATION_SEEDS = SeedRange("evaluation", EVAL_SEED_START, DATASET_SEED_START,
                             "python -m eval run / tables / matrix / benchmark (EVAL_SEED_START + i)")
NO_BOX = (-1, -1, -1, -1)  # target_bbox_px of a frame without a single target pixel
METADATA_VERSION = 1  # of the "pz_activetrack" part of a dataset's metadata
# The infos a recorded env adds to the tracker's own (units in docs/datasets.md).
GROUND_TRUTH = {
    "target_bbox_px": "int64 (4,): the target's box in the newest image, x, y, width, height in pixels (x right, "
                      f"y down, from the target mask); {list(NO_BOX)} when no target pixel is in view",
    "robot_poses": "float64 (robots, 3): x, y (m, world frame, arena centre 0) and heading (rad) of every robot, "
                   "in the order of metadata['pz_activetrack']['robots']",
    "state": "float32: the env's global state() (per robot x, y, cos and sin of the heading, wheel speeds; then "
             "step / max_cycles)",
}
TRACKER_INFO = {
    "distance_error": "m, |d - 0.2 m|", "angle_error": "rad, |bearing|", "distance_m": "m, centre to centre",
    "bearing_rad": "rad, + = target to the left", "target_pixels": "target pixels in the image",
    "target_visible_fraction": "share of the target's visible width in view and unobstructed, [0, 1]",
    "distractor_pixels": "pixels of distractor e-pucks", "reward_distance": "the reward's distance term",
    "reward_angle": "the reward's angle term", "lost_steps": "consecutive steps with the target lost",
    "step": "control steps since the reset",
    "success": "True at the step an episode reaches max_cycles with the target kept",
}
_NAME = re.compile(r"[^\w]+")


class RecordedTrackerEnv(gymnasium.Env):
    """The tracker of :func:`make_tracker_parallel_env`'s env, with ground-truth infos (module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 31.25}

    def __init__(self, setup: str = "setup1", env_kwargs: Mapping[str, Any] | None = None, frame_stack: int = 1,
                 target: str | None = None, render_mode: str | None = None) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        kwargs = config_values(env_kwargs or {})
        if render_mode is not None:
            kwargs["render_mode"] = render_mode
        self.render_mode = render_mode
        self.multi_agent_env = make_tracker_parallel_env(setup, kwargs, frame_stack, target_policy=make_target(target))
        self.observation_space = self.multi_agent_env.observation_space(TRACKER)
        self.action_space = self.multi_agent_env.action_space(TRACKER)

    @property
    def config(self) -> EnvConfig:
        return self.multi_agent_env.unwrapped.config

    def robot_names(self) -> list[str]:
        return list(self.multi_agent_env.unwrapped._world.robots)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        observations, infos = self.multi_agent_env.reset(seed=seed, options=options)
        return observations[TRACKER], self._with_ground_truth(infos[TRACKER])

    def step(self, action):
        observations, rewards, terminations, truncations, infos = self.multi_agent_env.step({TRACKER: action})
        return (observations[TRACKER], rewards[TRACKER], terminations[TRACKER], truncations[TRACKER],
                self._with_ground_truth(infos[TRACKER]))

    def target_bbox_px(self) -> tuple[int, int, int, int] | None:
        return self.multi_agent_env.unwrapped.target_bbox_px()

    def _with_ground_truth(self, info: dict) -> dict:
        env = self.multi_agent_env.unwrapped
        box = env.target_bbox_px()
        poses = [env._world.pose(name) for name in env._world.robots]
        return {**info, "target_bbox_px": np.array(NO_BOX if box is None else box, np.int64),
                "robot_poses": np.array(poses, np.float64).reshape(len(poses), 3), "state": env.state()}

    def render(self):
        return self.multi_agent_env.render()

    def close(self) -> None:
        self.multi_agent_env.close()


if ENV_ID not in gymnasium.registry:
    # no max_episode_steps: the env truncates at max_cycles itself
    gymnasium.register(ENV_ID, entry_point=f"{__name__}:RecordedTrackerEnv")


def config_values(kwargs: Mapping[str, Any]) -> dict:
    """``kwargs`` as the env's config types: a spec read back from JSON holds lists and dicts
    where the config has tuples and dataclasses. ``world`` stays a dict of overrides, which
    :func:`pz_activetrack.envs.setups.env_kwargs` merges with the setup's own world."""
    flat = {k: v for k, v in kwargs.items() if k != "world"}
    config = EnvConfig.from_dict(_jsonable(flat))
    values = {name: getattr(config, name) for name in flat}
    if "world" in kwargs:
        values["world"] = kwargs["world"]
    return values


def _jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _jsonable(dataclasses.asdict(value))
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_jsonable(v) for v in value]
    return value


@dataclass(frozen=True)
class RecordSpec:
    """What to record: a tracker against a setup's (or another) target, on consecutive seeds."""

    tracker: str  # a baseline's name, a run folder, a model.zip or a torch export (eval.runner's specs)
    setup: str = "setup1"  # one tracker and one target: no team setup
    target: str | None = None  # a target spec (eval's --target); None: the setup's own
    action_type: str = "discrete"  # a baseline's action space; learned trackers use their own
    episodes: int = 10
    seed_start: int = DATASET_SEED_START
    env_overrides: Mapping[str, Any] = field(default_factory=dict)  # EnvConfig fields, e.g. {"max_cycles": 30}

    def __post_init__(self) -> None:
        get_setup(self.setup)
        if self.setup in TEAMS:
            raise ConfigError(f"{self.setup} is a team setup; a recording follows one tracker and one target")
        if self.episodes < 1:
            raise ConfigError(f"--episodes must be >= 1, got {self.episodes}")
        if self.seed_start < 0:
            raise ConfigError(f"--seed-start must be >= 0, got {self.seed_start}")

    @property
    def seeds(self) -> SeedRange:
        return SeedRange("dataset", self.seed_start, self.seed_start + self.episodes, "this recording")

    def shared_seeds(self) -> list[str]:
        """The names of the other seed ranges (training, validation, evaluation) these episodes' seeds meet."""
        others = [r for r in RESERVED_SEED_RANGES if r.name != "datasets"]  # a dataset's own range is fine
        return [r.name for r in (*others, EVALUATION_SEEDS) if r.overlaps(self.seeds)]

    def env_spec_kwargs(self) -> dict:
        """The :class:`RecordedTrackerEnv` arguments (JSON) that build the env of
        :class:`eval.runner.EpisodeRunner` for this tracker, target and setup."""
        kwargs, frame_stack = tracker_env_kwargs(self.tracker, self.action_type)
        kwargs.update(target_env_kwargs(self.target))
        kwargs.update(self.env_overrides)
        return {"setup": self.setup, "env_kwargs": _jsonable(kwargs), "frame_stack": frame_stack,
                "target": self.target}

    def default_name(self) -> str:
        """A dataset name from the setup, the tracker and a non-default target."""
        parts = [self.setup, Path(self.tracker).name] + ([target_label(self.target)] if self.target else [])
        return "-".join(_NAME.sub("_", p).strip("_") or "x" for p in parts)


@dataclass
class Episode:
    """One recorded episode, Minari's layout: one more observation and info than actions."""

    seed: int
    observations: np.ndarray  # (T + 1, ...) the tracker's images, as the env returned them
    actions: np.ndarray  # (T, ...) the tracker's actions
    rewards: np.ndarray  # (T,) float64
    terminations: np.ndarray  # (T,) bool
    truncations: np.ndarray  # (T,) bool
    infos: dict[str, np.ndarray]  # every info key, stacked over the T + 1 infos

    def __len__(self) -> int:
        return len(self.rewards)


class Recorder:
    """The env of a :class:`RecordSpec` (made with ``gymnasium.make``, so it has its spec) and
    the tracker's policy; built before anything is written, so that a tracker that cannot
    be loaded or a target that cannot be built fails first."""

    def __init__(self, spec: RecordSpec) -> None:
        self.spec = spec
        self.env = gymnasium.make(ENV_ID, **spec.env_spec_kwargs())
        try:
            self.policy = make_tracker(spec.tracker, self.env.unwrapped.multi_agent_env)
        except BaseException:
            self.env.close()
            raise

    def episodes(self, progress: bool = False) -> Iterator[Episode]:
        bar = progress_bar(total=self.spec.episodes, desc=f"recording {Path(self.spec.tracker).name}", unit="ep",
                           enabled=progress, leave=False)
        for i in range(self.spec.episodes):
            yield self.play(self.spec.seed_start + i)
            bar.update()
        bar.close()

    def play(self, seed: int) -> Episode:
        """The episode of ``seed``, played as :meth:`eval.runner.EpisodeRunner.run` plays it."""
        env, policy = self.env, self.policy
        observation, info = env.reset(seed=seed)
        policy.reset(seed)
        if getattr(policy, "uses_first_frame_box", False):
            policy.start(observation, env.unwrapped.target_bbox_px())
        observations, infos = [np.array(observation)], [info]
        actions, rewards, terminations, truncations = [], [], [], []
        done = False
        while not done:
            action = policy.act(observation, info) if policy.uses_info else policy.act(observation)
            if not fits(env.action_space, action):
                raise ConfigError(f"tracker {self.spec.tracker!r} cannot act in this env: its action {action!r} is "
                                  f"not in the env's action space {env.action_space} (action_type "
                                  f"{env.unwrapped.config.action_type!r}); record it in the env it was trained in")
            observation, reward, terminated, truncated, info = env.step(action)
            observations.append(np.array(observation))
            actions.append(np.asarray(action))
            rewards.append(float(reward))
            terminations.append(bool(terminated))
            truncations.append(bool(truncated))
            infos.append(info)
            done = terminated or truncated
        return Episode(seed, np.stack(observations), np.stack(actions), np.array(rewards, np.float64),
                       np.array(terminations), np.array(truncations),
                       {key: np.stack([np.asarray(i[key]) for i in infos]) for key in infos[0]})

    def metadata(self) -> dict:
        """What a dataset records of its making (the ``pz_activetrack`` part of its metadata)."""
        spec = self.spec
        return {
            "version": METADATA_VERSION,
            "package_version": pz_activetrack.__version__,
            "code": git_commit(),
            "tracker": {"spec": spec.tracker, "name": Path(spec.tracker).name, "action_type": spec.action_type,
                        "deterministic": True},
            "target": {"spec": spec.target, "name": target_label(spec.target)},
            "setup": spec.setup,
            "env_id": ENV_ID,
            "env_kwargs": dict(self.env.spec.kwargs),
            "env_config": self.env.unwrapped.config.to_dict(),
            "seed_start": spec.seed_start,
            "seeds": list(range(spec.seeds.start, spec.seeds.stop)),
            "seeds_shared_with": spec.shared_seeds(),
            "robots": self.env.unwrapped.robot_names(),
            "no_box": list(NO_BOX),
            "ground_truth": GROUND_TRUTH,
            "tracker_info": TRACKER_INFO,
        }

    def close(self) -> None:
        self.env.close()


def fits(space: gymnasium.Space, action: Any) -> bool:
    """Whether ``action`` is of ``space``'s kind: an index of a Discrete space, a number array
    of a Box's shape (its range is the env's to check: ``clip_actions`` clips it instead)."""
    value = np.asarray(action)
    if isinstance(space, gymnasium.spaces.Box):
        return value.shape == space.shape and value.dtype.kind in "fiu"
    return space.contains(value)


@contextlib.contextmanager
def staged(root: Path, relative: str, overwrite: bool) -> Iterator[Path]:
    """A temporary folder beside the output (hidden, in ``root``) to write ``relative`` into;
    on success ``root / relative`` is replaced by it, on any error (a full disk, an
    interrupt) it is removed, so a failed recording leaves neither a half-written dataset
    nor a changed old one. Hidden folders are skipped by Minari's listings, so not even a
    killed process's leftovers show up as a dataset."""
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=root, prefix=f".{Path(relative).name}.tmp-"))
    try:
        yield tmp
        final, built = root / relative, tmp / relative
        if not final.exists():
            final.parent.mkdir(parents=True, exist_ok=True)
            built.rename(final)
            return
        if not overwrite:
            raise RunExistsError(f"{final} appeared while recording; pass --overwrite to replace it")
        aside = tmp / ".replaced"  # renames, not copies: the old dataset goes only once the new one is in place
        final.rename(aside)
        try:
            built.rename(final)
        except BaseException:
            aside.rename(final)
            raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


@contextlib.contextmanager
def environment_variable(name: str, value: str) -> Iterator[None]:
    """``os.environ[name] = value`` inside the block, the old value (or none) after it."""
    old = os.environ.get(name)
    os.environ[name] = value
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = old


def folder_size(path: Path) -> int:
    """Bytes of the files under ``path``."""
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def record_staged(spec: RecordSpec, out: str | Path, name: str, overwrite: bool, fmt: str,
                  require: Callable[[], None], write: Callable[[Recorder, Path], int]) -> dict:
    """The part every format's writer shares: refuse an existing dataset ``out / name``
    without ``overwrite``, check the format's library (``require``), play ``spec``'s
    episodes through ``write(recorder, staging)`` (which writes the dataset under the
    hidden staging folder and returns the steps written), move the result into place, and
    report what was written. A failure (a full disk, a tracker that cannot act in the env)
    leaves ``out`` as it was."""
    out = check_writable(out)
    final = out / name
    if final.exists() and not overwrite:
        raise RunExistsError(f"dataset {name} already exists in {out}; pass --overwrite to replace it or choose "
                             "another --name")
    require()
    started = time.perf_counter()
    recorder = Recorder(spec)
    try:
        with removed_if_unused(out), staged(out, name, overwrite) as tmp:
            steps = write(recorder, tmp)
    except OSError as exc:
        if isinstance(exc, ActiveTrackError):
            raise
        raise OutputError(f"cannot write dataset {name} in {out} ({exc.strerror or exc}); nothing was written "
                          "there (free some space or choose another --out)") from exc
    finally:
        recorder.close()
    return {"format": fmt, "dataset_id": name, "root": str(out), "path": str(final), "episodes": spec.episodes,
            "steps": steps, "size_bytes": folder_size(final), "wall_s": round(time.perf_counter() - started, 2),
            "seed_start": spec.seed_start}

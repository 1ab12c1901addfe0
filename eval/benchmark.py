"""Score any tracker on the benchmark protocol (:mod:`eval.protocol`): ``python -m eval benchmark``.

A tracker is an :mod:`eval.runner` spec (a shipped tracker's name, a run folder, a
``model.zip``, a torch export, a baseline) or ``module:Class``: a class constructed without
arguments, with ``reset(seed)``, ``act(observation)`` and an ``action_type`` attribute
(``"discrete"`` or ``"continuous"``) naming the action space it wants. Such a class plays
in the env a baseline of that action space gets (the 64 x 64 RGB camera, no frame
stacking, every other setting the default), so it sees what the shipped trackers see.

Each level is played on the protocol's seeds by :class:`eval.runner.EpisodeRunner`, with a
per-step recorder (:class:`StepRecorder`) for the tracking band and the contacts. Each
finished level is kept in ``OUT/levels/<level>.json`` with what it was measured for (the
tracker's digest, the level and its target's digest, the seeds): an interrupted run goes on
where it stopped, and a changed tracker or target is played again.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import json
import multiprocessing
import re
import time
from dataclasses import asdict, dataclass
from importlib.metadata import version
from pathlib import Path

from pz_activetrack.exceptions import ConfigError, RunNotFoundError
from pz_activetrack.policies.export_files import TORCH_EXPORT_FILE
from pz_activetrack.policies.targets import target_label
from pz_activetrack.tools import home
from pz_activetrack.tools.atomic import write_json_atomic
from pz_activetrack.tools.cli import check_writable, progress_bar, removed_if_unused
from pz_activetrack.tools.runs import git_commit, package_versions, run_config

from .protocol import CONTACT_TOLERANCE_M, EPISODES, QUICK_EPISODES, Level, definition, protocol_levels
from .runner import BASELINES, EpisodeRunner, learned_tracker_model, one_torch_thread, tracker_env_kwargs
from .scorecard import StepRecord, build_card, contact_kind, episode_scores, write_card

CLASS_SPEC = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")
ACTION_TYPES = ("discrete", "continuous")
TRACKER = "tracker_0"


def is_class_spec(spec: str) -> bool:
    """Whether ``spec`` names a ``module:Class`` tracker (and not a file that exists)."""
    return bool(CLASS_SPEC.match(spec)) and not Path(spec).exists()


def load_tracker_class(spec: str) -> type:
    """The class of a ``module:Class`` spec, checked to follow the tracker interface."""
    module, _, name = spec.partition(":")
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"tracker {spec!r}: cannot import {name} from {module} ({exc})") from None
    if not inspect.isclass(cls):
        raise ConfigError(f"tracker {spec!r} is not a class")
    if not (callable(getattr(cls, "reset", None)) and callable(getattr(cls, "act", None))):
        raise ConfigError(f"tracker {spec!r} has no reset(seed) and act(observation) methods")
    if getattr(cls, "action_type", None) not in ACTION_TYPES:
        raise ConfigError(f"tracker {spec!r}: its action_type attribute must be 'discrete' or 'continuous', got "
                          f"{getattr(cls, 'action_type', None)!r}")
    return cls


@dataclass(frozen=True)
class TrackerInfo:
    """What a score card says of its tracker."""

    spec: str  # what the runner is given (a shipped name resolved to its folder)
    name: str
    kind: str  # baseline, learned, export or class
    action_type: str
    digest: str  # sha256 of the model file (of a class: its module's source), or the baseline's name
    config: dict


def _sha256(path: Path) -> str:
    return "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest()


def describe_tracker(spec: str, action_type: str = "continuous") -> TrackerInfo:
    """Resolve and check ``spec`` (a missing or unreadable model fails here, before any episode)."""
    if spec in BASELINES:
        return TrackerInfo(spec, f"{spec} ({action_type})", "baseline", action_type, spec,
                           {"action_type": action_type})
    if is_class_spec(spec):
        cls = load_tracker_class(spec)
        source = inspect.getsourcefile(cls)
        digest = _sha256(Path(source)) if source else f"class:{spec}"
        return TrackerInfo(spec, spec, "class", cls.action_type, digest, {"class": spec, "source": source})
    resolved = home.resolve_tracker(spec)
    try:
        model = learned_tracker_model(resolved)
    except RunNotFoundError as exc:
        names = home.shipped(home.trackers_dir())
        raise RunNotFoundError(f"{exc}; or module:Class; shipped trackers: {', '.join(names) or 'none'}") from None
    kwargs, _ = tracker_env_kwargs(resolved)
    kind = "export" if model.name == TORCH_EXPORT_FILE else "learned"
    return TrackerInfo(resolved, model.parent.name, kind, kwargs["action_type"], _sha256(model), run_config(model))


class ClassTracker:
    """A ``module:Class`` tracker as the runner calls it (observation only)."""

    uses_info = False

    def __init__(self, cls: type) -> None:
        self.policy = cls()

    def reset(self, seed=None) -> None:
        self.policy.reset(seed)

    def act(self, observation):
        return self.policy.act(observation)


def tracker_contacts(world, tracker: str = TRACKER, tolerance_m: float = CONTACT_TOLERANCE_M) -> tuple[str, ...]:
    """The kinds of what ``tracker`` touches now (PhysX contacts closer than ``tolerance_m``)."""
    kinds = set()
    for contact in world.scene.get_contacts():
        names = [body.entity.name for body in contact.bodies]
        if tracker not in names or not any(point.separation < tolerance_m for point in contact.points):
            continue
        kind = contact_kind(names[1] if names[0] == tracker else names[0], world.robots)
        if kind is not None:
            kinds.add(kind)
    return tuple(sorted(kinds))


class StepRecorder:
    """``on_step`` callback of :meth:`EpisodeRunner.run`: one :class:`StepRecord` per control step."""

    def __init__(self) -> None:
        self.records: list[StepRecord] = []
        self._after_reset = True

    def start(self) -> None:
        self.records, self._after_reset = [], True

    def __call__(self, env, observation, info: dict) -> None:
        if self._after_reset:  # the first call follows the reset: no step was taken yet
            self._after_reset = False
            return
        self.records.append(StepRecord(int(info["target_pixels"]), float(info["distance_error"]),
                                       float(info["angle_error"]), tracker_contacts(env.unwrapped._world)))


class BenchmarkRunner(EpisodeRunner):
    """An :class:`EpisodeRunner` that also plays ``module:Class`` trackers and scores the
    benchmark's per-episode metrics."""

    def __init__(self, tracker: str, setup: str, action_type: str, env_overrides: dict | None,
                 target: str | None) -> None:
        if is_class_spec(tracker):
            cls = load_tracker_class(tracker)
            # the env a baseline of the class's action space gets; its policy then replaced
            super().__init__("random", setup, cls.action_type, env_overrides, target)
            self.policy = ClassTracker(cls)
        else:
            super().__init__(tracker, setup, action_type, env_overrides, target)
        self.recorder = StepRecorder()

    def play(self, seed: int) -> dict:
        self.recorder.start()
        metrics = self.run(seed, on_step=self.recorder)
        lost_min_pixels = self.env.unwrapped.config.lost_min_pixels
        return {**metrics, **episode_scores(self.recorder.records, self.max_cycles, lost_min_pixels)}

    def facts(self) -> dict:
        return {"max_cycles": self.max_cycles, "lost_min_pixels": self.env.unwrapped.config.lost_min_pixels}


_WORKER: BenchmarkRunner | None = None
_WORKER_ERROR: BaseException | None = None


def _init_worker(args) -> None:
    # as eval.runner's workers: an error kept for the first task (an initializer that raises
    # makes the pool start new workers forever), one torch thread where a learned policy runs
    global _WORKER, _WORKER_ERROR
    try:
        _WORKER = BenchmarkRunner(*args)
    except Exception as exc:
        _WORKER_ERROR = exc
    one_torch_thread()


def _play_one(seed: int) -> tuple[dict, dict]:
    if _WORKER_ERROR is not None:
        raise _WORKER_ERROR
    return _WORKER.play(seed), _WORKER.facts()


def play_level(tracker: TrackerInfo, level: Level, seeds: list[int], processes: int = 1,
               env_overrides: dict | None = None, progress: bool = True) -> tuple[list[dict], dict]:
    """The per-episode results of ``seeds`` on ``level`` (in seed order) and the env's facts."""
    args = (tracker.spec, level.setup, tracker.action_type, env_overrides, level.target)
    bar = progress_bar(total=len(seeds), desc=level.name, unit="ep", enabled=progress, leave=False)
    per_episode: list[dict] = []
    if processes <= 1:
        runner = BenchmarkRunner(*args)
        try:
            for seed in seeds:
                per_episode.append(runner.play(seed))
                bar.update()
            facts = runner.facts()
        finally:
            runner.close()
    else:
        context = multiprocessing.get_context("spawn")
        with context.Pool(min(processes, len(seeds)), initializer=_init_worker, initargs=(args,)) as pool:
            for episode, worker_facts in pool.imap_unordered(_play_one, seeds):
                per_episode.append(episode)
                facts = worker_facts  # the same in every worker
                bar.update()
        per_episode.sort(key=lambda e: e["seed"])
    bar.close()
    return per_episode, facts


def _target_digest(level: Level) -> str | None:
    if level.target is None:
        return None
    folder = Path(level.target)
    for name in (TORCH_EXPORT_FILE, "model.zip", "config.json"):  # config.json: a parametrised target's all
        if (folder / name).is_file():
            return _sha256(folder / name)
    return None


def run_benchmark(tracker: str, out: Path, episodes: int | None = None, quick: bool = False, processes: int = 1,
                  action_type: str = "continuous", progress: bool = True, *, only_levels: list[str] | None = None,
                  env_overrides: dict | None = None, targets_dir: Path | None = None) -> dict:
    """Play the protocol and write the score card to ``out``; returns the card. ``only_levels``
    and ``env_overrides`` are for tests: a card made with them records them as deviations,
    and is refused by ``compare`` and the leaderboard."""
    if quick and episodes is not None:
        raise ConfigError("--quick plays 3 episodes a level; it takes no --episodes")
    if processes < 1:
        raise ConfigError(f"--processes must be >= 1, got {processes}")
    if action_type not in ACTION_TYPES:
        raise ConfigError(f"action type must be one of {ACTION_TYPES}, got {action_type!r}")
    count = QUICK_EPISODES if quick else (EPISODES if episodes is None else episodes)
    protocol = definition(count)
    info = describe_tracker(tracker, action_type)
    levels = protocol_levels(targets_dir)
    deviations = []
    if only_levels is not None:
        unknown = sorted(set(only_levels) - {level.name for level in levels})
        if unknown:
            raise ConfigError(f"unknown levels {unknown}; the protocol's are {[level.name for level in levels]}")
        levels = [level for level in levels if level.name in only_levels]
        deviations.append(f"levels restricted to {[level.name for level in levels]}")
    if env_overrides:
        deviations.append(f"env overrides {env_overrides}")
    check_writable(out)
    seeds = list(range(protocol["seeds"]["start"], protocol["seeds"]["stop"]))
    results = []
    # Fixed when the run starts: a commit made while a long card plays (of its finished levels,
    # say) moves HEAD, not the code that plays the levels still to come.
    played = _where(processes)
    with removed_if_unused(out, used=lambda: (out / "levels").is_dir()):
        for level in progress_bar(levels, desc="benchmark", unit="level", enabled=progress):
            results.append(_level(info, level, seeds, processes, env_overrides, out, progress, played))
    environment = {**_where(processes), "versions": {**package_versions(), "rliable": version("rliable")}}
    tracker_record = {**asdict(info), "spec": home.portable(info.spec)}
    card = build_card(tracker_record, protocol, results, quick, deviations, environment)
    card["wall_s"] = round(sum(level["wall_s"] for level in results), 1)
    write_card(card, out)
    return card


def _where(processes: int) -> dict:
    """The code, CPU and inference settings that play (or assemble) a card now."""
    # optional dependency: the train extra (torch), as for the rest of a score card (rliable)
    from pz_activetrack.policies.portable_inference import inference_environment

    return {"git_commit": git_commit(), "inference": inference_environment(), "processes": processes}


def _level(info: TrackerInfo, level: Level, seeds: list[int], processes: int, env_overrides: dict | None,
           out: Path, progress: bool, played: dict) -> dict:
    """One level's entry of the card: kept from ``OUT/levels`` when measured for the same things;
    a level played now records ``played``, where the run started (``_where``)."""
    key = {"tracker_digest": info.digest, "action_type": info.action_type, "level": level.as_dict(),
           "target_digest": _target_digest(level), "seeds": [seeds[0], seeds[-1] + 1], "env_overrides": env_overrides}
    path = out / "levels" / f"{level.name}.json"
    if path.is_file():
        try:
            kept = json.loads(path.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError):
            kept = {}
        if kept.get("key") == key:
            return kept["level"]
    start = time.perf_counter()
    per_episode, facts = play_level(info, level, seeds, processes, env_overrides, progress)
    wall = time.perf_counter() - start
    entry = {**level.as_dict(), "target_label": target_label(level.target), "target_digest": key["target_digest"],
             **facts, "wall_s": round(wall, 1), "seconds_per_episode": round(wall / len(seeds), 2),
             "played": played, "per_episode": per_episode}
    write_json_atomic(path, {"key": key, "level": entry})
    return entry

"""Train an evasive target against a frozen tracker by searching its controller's parameters.

    python -m experiments.escape_search --tracker crowd_discrete_td --setup crowd_train --out runs/escape/crowd

The policy is :class:`scripted_targets.ObstacleHugger` (hug obstacles so that they hide
the target), the learning the cross-entropy method (CEM; Rubinstein 1999, the black-box
policy search of e.g. Szita and Lorincz 2006): each generation draws ``population``
parameter vectors from a diagonal Gaussian over the normalised box ``PARAM_BOUNDS``
(candidate 0 is the mean itself, so the learning curve is the mean's), plays each for
``episodes`` episodes of the training level against the frozen tracker (the same seeds for
every candidate of a generation, new ones every generation), and refits the Gaussian to
the ``elite`` best. A candidate's fitness per episode is 0 if the tracker kept the target,
and ``1 + 0.5 (1 - t / max_cycles)`` if it lost it at step ``t``: escaping at all counts
most, escaping sooner breaks ties.

The game is the scripted targets' (``ObstacleHugger.TARGET_ENV``: the 0.6 speed limit, the
16-ray scan; the lost rule unchanged). Seeds: ``SEARCH_SEED_START + g * episodes + j`` for
episode ``j`` of generation ``g``, inside the training range of
:data:`eval.protocol.RESERVED_SEED_RANGES`.

Writes ``OUT/target/config.json`` (a parametrised target that ``eval run --target``,
``eval matrix`` and ``mix:`` take: the policy, the mean's parameters, its ``target_env``,
the tracker, the settings and the env steps used), ``OUT/search.csv`` (every candidate's
parameters, fitness, lost rate and steps) and ``OUT/state.json``, the resume point: run the
same command again and it goes on from the last finished generation.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import multiprocessing
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eval.runner import VALIDATION_SEED_START, EpisodeRunner, one_torch_thread, tracker_env_kwargs
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.tools import home
from pz_activetrack.tools.atomic import write_json_atomic, write_text_atomic
from pz_activetrack.tools.cli import OutputOptions, check_writable, info, parse, progress_bar, run_main
from scripted_targets.escape import PARAM_BOUNDS, TARGET_ENV, HuggerParams
from train.config import SetupName

PROG = "python -m experiments.escape_search"
POLICY = "scripted_targets.escape:ObstacleHugger"
SEARCH_SEED_START = 20_000  # in the training range (0-499999), clear of train's and the adversary's seeds
NAMES = tuple(PARAM_BOUNDS)
LOW = np.array([PARAM_BOUNDS[n][0] for n in NAMES])
HIGH = np.array([PARAM_BOUNDS[n][1] for n in NAMES])


@dataclass(frozen=True)
class EscapeSearchCommand(OutputOptions):
    """Tune an ObstacleHugger target against a frozen tracker with the cross-entropy method
    (see the module docstring)."""

    tracker: str = "crowd_discrete_td"
    """the frozen tracker (a run folder or a shipped tracker's name)"""
    setup: SetupName = "crowd_train"
    """the training level"""
    generations: int = 8
    """CEM generations"""
    population: int = 10
    """candidates per generation (candidate 0: the current mean)"""
    elite: int = 3
    """candidates the Gaussian is refitted to"""
    episodes: int = 4
    """episodes per candidate (the same seeds within a generation)"""
    init_std: float = 0.2
    """initial standard deviation, in units of each parameter's range"""
    min_std: float = 0.03
    """floor of the standard deviation (keeps the search exploring)"""
    seed: int = 0
    """seed of the candidates' draws"""
    processes: int = 2
    """episode worker processes (the result does not depend on it)"""
    out: Path = Path("runs/escape")
    """output folder: OUT/target/, OUT/search.csv, OUT/state.json"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 1 <= self.elite < self.population:
            raise ConfigError(f"--elite must be in [1, --population), got {self.elite} of {self.population}")
        if self.generations < 1 or self.episodes < 1 or self.processes < 1:
            raise ConfigError("--generations, --episodes and --processes must be >= 1")
        if not 0 < self.min_std <= self.init_std <= 1:
            raise ConfigError("need 0 < --min-std <= --init-std <= 1")
        if SEARCH_SEED_START + self.generations * self.episodes > VALIDATION_SEED_START:
            raise ConfigError(f"--generations x --episodes must stay below {VALIDATION_SEED_START - SEARCH_SEED_START} "
                              "(the search's seeds stay in the training range)")

    def settings(self) -> dict:
        """What makes two searches the same search (a resume must match them)."""
        keep = ("setup", "population", "elite", "episodes", "init_std", "min_std", "seed")
        return {k: getattr(self, k) for k in keep}


def to_params(unit: np.ndarray) -> dict[str, float]:
    """Parameters from a point of the normalised box [0, 1]^d."""
    values = LOW + np.clip(unit, 0.0, 1.0) * (HIGH - LOW)
    return {name: round(float(v), 6) for name, v in zip(NAMES, values, strict=True)}


def to_unit(params: dict[str, float]) -> np.ndarray:
    return (np.array([params[n] for n in NAMES]) - LOW) / (HIGH - LOW)


def fitness(lost: bool, steps: int, max_cycles: int) -> float:
    return 1.0 + 0.5 * (1.0 - steps / max_cycles) if lost else 0.0


_WORKER: EpisodeRunner | None = None
_WORKER_ERROR: Exception | None = None


def _init_worker(tracker: str, setup: str) -> None:
    # An initializer that raises makes the pool start a new worker, forever: keep the error
    # and raise it from the first task instead (as eval.runner's workers do).
    global _WORKER, _WORKER_ERROR
    one_torch_thread()
    try:
        _WORKER = EpisodeRunner(tracker, setup, target="obstacle_hugger")
    except Exception as exc:
        _WORKER_ERROR = exc


def _play(task: tuple[int, dict, int]) -> tuple[int, dict, int]:
    """One episode of a candidate: (candidate, metrics, the level's max_cycles)."""
    if _WORKER_ERROR is not None:
        raise _WORKER_ERROR
    candidate, params, seed = task
    _WORKER.target_policy.configure(**params)
    return candidate, _WORKER.run(seed), _WORKER.max_cycles


def _load_state(out: Path, command: EscapeSearchCommand, tracker: str) -> dict:
    path = out / "state.json"
    fresh = {"tracker": tracker, "settings": command.settings(), "generation": 0, "env_steps": 0,
             "mean": to_unit(dataclasses.asdict(HuggerParams())).tolist(),
             "std": [command.init_std] * len(NAMES), "curve": []}
    if not path.is_file():
        return fresh
    try:
        state = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path} is corrupt ({exc}); delete it to start the search again") from exc
    if state.get("tracker") != tracker or state.get("settings") != command.settings():
        raise ConfigError(f"{out} holds a search with other settings ({state.get('settings')}, tracker "
                          f"{state.get('tracker')}); use another --out or delete {path}")
    return state


def _write_target(out: Path, state: dict, command: EscapeSearchCommand) -> Path:
    folder = out / "target"
    config = {"policy": POLICY, "params": to_params(np.array(state["mean"])), "target_env": TARGET_ENV,
              "trained_against": command.tracker, "setup": command.setup,
              "method": "cross-entropy method over ObstacleHugger's parameters (python -m experiments.escape_search)",
              "search": state["settings"], "generations": state["generation"], "env_steps": state["env_steps"],
              "curve": state["curve"]}
    write_json_atomic(folder / "config.json", config)
    if (out / "search.csv").is_file():  # the target folder carries its own training record
        write_text_atomic(folder / "search.csv", (out / "search.csv").read_text())
    return folder


def search(command: EscapeSearchCommand, progress: bool = True) -> dict:
    """Run (or resume) the search; returns the final state (see the module docstring)."""
    tracker = home.resolve_tracker(command.tracker)
    tracker_env_kwargs(tracker)  # a missing or unreadable tracker is an error before anything runs
    out = Path(command.out)
    state = _load_state(out, command, tracker)
    rows_path = out / "search.csv"
    rows = rows_path.read_text() if rows_path.is_file() else ""
    if state["generation"] >= command.generations:
        _write_target(out, state, command)
        return state
    context = multiprocessing.get_context("spawn")
    with context.Pool(command.processes, initializer=_init_worker, initargs=(tracker, command.setup)) as pool:
        while state["generation"] < command.generations:
            generation = state["generation"]
            rng = np.random.default_rng([command.seed, generation])
            mean, std = np.array(state["mean"]), np.array(state["std"])
            units = [mean] + [np.clip(mean + std * rng.standard_normal(len(NAMES)), 0.0, 1.0)
                              for _ in range(command.population - 1)]
            seeds = [SEARCH_SEED_START + generation * command.episodes + j for j in range(command.episodes)]
            tasks = [(c, to_params(u), s) for c, u in enumerate(units) for s in seeds]
            results: dict[int, list[dict]] = {c: [] for c in range(len(units))}
            bar = progress_bar(total=len(tasks), desc=f"generation {generation + 1}", unit="ep", enabled=progress,
                               leave=False)
            cycles = set()
            for candidate, metrics, level_cycles in pool.imap_unordered(_play, tasks):
                results[candidate].append(metrics)
                cycles.add(level_cycles)
                bar.update()
            max_cycles = cycles.pop()
            bar.close()
            scores, lines = [], io.StringIO()
            writer = csv.writer(lines)
            if not rows:
                writer.writerow(["generation", "candidate", "fitness", "lost_rate", "mean_steps", *NAMES])
            for c, unit in enumerate(units):
                episodes = results[c]
                score = float(np.mean([fitness(e["lost"], e["steps"], max_cycles) for e in episodes]))
                scores.append(score)
                params = to_params(unit)
                writer.writerow([generation, c, round(score, 4), np.mean([e["lost"] for e in episodes]),
                                 np.mean([e["steps"] for e in episodes]), *params.values()])
                state["env_steps"] += int(sum(e["steps"] for e in episodes))
            order = np.argsort(scores)[::-1][:command.elite]
            elite = np.array([units[i] for i in order])
            state["mean"] = elite.mean(axis=0).tolist()
            state["std"] = np.maximum(elite.std(axis=0), command.min_std).tolist()
            lost_rate = float(np.mean([e["lost"] for e in results[0]]))
            state["curve"].append({"generation": generation, "mean_fitness": round(scores[0], 4),
                                   "mean_lost_rate": lost_rate, "best_fitness": round(max(scores), 4),
                                   "env_steps": state["env_steps"]})
            state["generation"] = generation + 1
            rows += lines.getvalue()
            write_text_atomic(rows_path, rows)
            write_json_atomic(out / "state.json", state)
            _write_target(out, state, command)
            info(f"{PROG}: generation {generation + 1}/{command.generations}: the mean lost "
                 f"{lost_rate:.0%} of {command.episodes}, best fitness {max(scores):.2f}, "
                 f"{state['env_steps']} env steps so far")
    return state


def main(argv: list[str] | None = None) -> int:
    def body(args: list[str]) -> int:
        command = parse(EscapeSearchCommand, args, PROG)
        check_writable(command.out)
        state = search(command, progress=not command.quiet)
        info(f"{PROG}: wrote {Path(command.out) / 'target'} after {state['generation']} generations, "
             f"{state['env_steps']} env steps")
        return 0

    return run_main(PROG, body, argv)


if __name__ == "__main__":
    sys.exit(main())

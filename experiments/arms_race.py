"""The arms race: alternating best responses and hardening rounds (after AD-VAT), from a
tracker and the targets it was already hardened against.

    python -m experiments.arms_race --tracker crowd_hardened --targets crowd_adversary --rounds 2 --out runs/race

Round ``i`` (``1..R``), in ``OUT/round_i/``:

1. **best response**: :func:`experiments.exploit.exploitability` against the current
   tracker (the parameter search of :mod:`experiments.escape_search` on the training
   level, ``--generations`` generations, then 100 episodes of the test level against the
   target it found): ``OUT/round_i/search/target`` and ``OUT/round_i/exploit.json``, the
   current tracker's exploitability;
2. **plain tracking**: the current tracker against the test level's own scripted target on
   the same evaluation seeds (``OUT/round_i/plain.json``), to show whether hardening
   costs ordinary tracking;
3. **hardening**: :func:`train.imitation.imitate` (behaviour cloning, then DAgger, from the
   privileged expert following at ``--expert-safe-distance-m``) against the mix of every
   target so far: the ``--targets``, each round's best response, and the training level's
   scripted target (``mix:crowd_adversary,obstacle_course`` plus the new ones, for the
   defaults): ``OUT/round_i/tracker/``, the next round's tracker.

Each round's hardening starts as ``trackers/crowd_hardened``'s did (the imitation's
defaults: the setup-1 discrete TD weights, 4 rounds of 8,000 env steps) and sees every
target found so far, so a later tracker answers all earlier best responses, not only the
last. After round R, round ``R + 1`` has steps 1 and 2 only: the last tracker's
exploitability and plain lost rate. A race with more ``--rounds`` later goes on from there.

Writes ``OUT/race.json`` (the settings; per round the tracker measured, its exploitability
and plain lost rate with 95 % Wilson intervals, the target found, the env steps of the
search and of the hardening, the tracker the round trained), ``OUT/race.csv`` (one row per
round) and ``OUT/race.md`` (:func:`summary_table`), rewritten after every step. Every step
keeps what it finished: the search and the imitation resume where they stopped, and an
``exploit.json`` or ``plain.json`` with the same settings, newer than its tracker's model,
is kept; so the same command continues a stopped race and trains nothing twice. Other
settings (more or fewer ``--rounds`` and other ``--processes`` aside) into the same
``--out`` are refused.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tyro

from eval.metrics import wilson_ci95
from eval.runner import EVAL_SEED_START, evaluate
from pz_activetrack.envs.setups import get_setup
from pz_activetrack.exceptions import ConfigError, RunExistsError
from pz_activetrack.policies.targets import SCRIPTED_TARGETS, make_target
from pz_activetrack.tools import home
from pz_activetrack.tools.atomic import write_json_atomic, write_text_atomic
from pz_activetrack.tools.cli import OutputOptions, check_writable, info, parse, removed_if_unused, run_main
from pz_activetrack.tools.runs import model_path
from train.config import SetupName
from train.imitation import ImitationConfig, imitate, load_state

from .escape_search import EscapeSearchCommand
from .exploit import ExploitCommand, exploitability

PROG = "python -m experiments.arms_race"
RACE_FILE = "race.json"
# settings a continued race may change: how far it goes, and how many workers (results do not depend on them)
FREE_SETTINGS = ("rounds", "processes")
CSV_COLUMNS = ("round", "final", "tracker", "exploitability", "exploitability_low", "exploitability_high",
               "plain_lost_rate", "plain_lost_rate_low", "plain_lost_rate_high", "target", "search_env_steps",
               "hardened", "imitation_env_steps")


@dataclass(frozen=True)
class ArmsRaceCommand(OutputOptions):
    """Alternate best-response searches and imitation hardening, measuring each tracker's exploitability and plain
    lost rate (see the module docstring)."""

    tracker: str = "crowd_hardened"
    """the tracker the race starts from (a run folder or a shipped tracker's name)"""
    targets: tuple[str, ...] = ("crowd_adversary",)
    """targets the starting tracker was already hardened against; every hardening round keeps them in its mix
    (target specs: a shipped target's name, a scripted name, a target folder, a saved model)"""
    rounds: int = 2
    """hardening rounds; one more best response then measures the last tracker. A rerun with more continues"""
    generations: int = ExploitCommand.generations
    """CEM generations of each best response (python -m experiments.exploit's budget, so its figures compare)"""
    train_setup: SetupName = ExploitCommand.train_setup
    """the level the best responses and the hardening train on; its scripted target joins every mix"""
    eval_setup: SetupName = ExploitCommand.eval_setup
    """the level exploitability and the plain lost rate are measured on"""
    episodes: int = ExploitCommand.episodes
    """evaluation episodes of each measurement (the evaluation seeds, 1000000 on)"""
    iterations: int = 4
    """DAgger rounds of each hardening (as trackers/crowd_hardened was trained)"""
    steps_per_iteration: int = 8_000
    """env steps collected per DAgger round (whole episodes)"""
    expert_safe_distance_m: float = 0.12
    """distance the privileged expert follows at while it teaches (the env and its rewards keep 0.2 m): following
    closer keeps the sight line short, so an obstacle the target rounds cuts it less often; the privileged
    controller at 0.12 m lost the searched adversary in 0 of 20 crowd_test episodes, at 0.2 m in 20 of 20
    (docs/adversarial.md)"""
    search_population: int | None = None
    """candidates per CEM generation (None: experiments.exploit's, the search's default)"""
    search_elite: int | None = None
    """candidates the CEM refits to (None: experiments.exploit's, the search's default; below the population)"""
    search_episodes: int | None = None
    """episodes per candidate (None: experiments.exploit's, the search's default)"""
    processes: int = 1
    """episode worker processes of the searches and evaluations (the results do not depend on it)"""
    out: Path = Path("runs/race")
    """output folder: OUT/round_i/, OUT/race.json, OUT/race.csv, OUT/race.md"""
    imitation_env_overrides: tyro.conf.Suppress[dict[str, Any]] = field(default_factory=dict)
    """EnvConfig fields of the hardening's episodes that differ from the setup's (not on the command line; tests
    shorten episodes); measurements always play the levels' own episodes"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.rounds < 1:
            raise ConfigError(f"--rounds must be >= 1, got {self.rounds}")
        if "," in str(self.out):
            raise ConfigError(f"--out {self.out}: a comma in the folder would split the hardening's mix:A,B target "
                              "spec; choose another --out")
        for spec in self.targets:
            if "," in spec or spec.startswith("mix:") or not spec.strip():
                raise ConfigError(f"--targets {spec!r}: name one target per argument (no mix:, no commas)")
        self.exploit_command(self.tracker, self.out)  # its checks (generations, episodes, processes)
        try:
            self.search_command(self.tracker, self.out)
        except ConfigError as exc:
            raise ConfigError(f"the best response's search (--search-population, --search-elite, --search-episodes, "
                              f"--generations): {exc}") from None
        self.imitation_config(self.hardening_targets([]))  # its checks (iterations, steps, distance, overrides)

    def settings(self) -> dict:
        """The race's settings as race.json records them (output options left out)."""
        skip = {f.name for f in dataclasses.fields(OutputOptions)}
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in skip}
        return json.loads(json.dumps(values, default=str))

    def exploit_command(self, tracker: str, folder: Path) -> ExploitCommand:
        """Step 1's best response and measurement: experiments.exploit's, with the search settings given here."""
        return ExploitCommand(tracker=tracker, generations=self.generations, population=self.search_population,
                              elite=self.search_elite, search_episodes=self.search_episodes,
                              train_setup=self.train_setup, eval_setup=self.eval_setup, episodes=self.episodes,
                              processes=self.processes, out=Path(folder), quiet=True)

    def search_command(self, tracker: str, folder: Path) -> EscapeSearchCommand:
        """The best response's search in ``folder``."""
        return self.exploit_command(tracker, folder).search_command(tracker)

    def scripted_target(self) -> str:
        """The training level's own scripted target (a name of SCRIPTED_TARGETS)."""
        return get_setup(self.train_setup).target

    def hardening_targets(self, found: list[str]) -> str:
        """The hardening's target: the mix of the --targets, the best responses ``found`` so far and the training
        level's scripted target (each once, in that order)."""
        return "mix:" + ",".join(dict.fromkeys([*self.targets, *found, self.scripted_target()]))

    def imitation_config(self, target: str) -> ImitationConfig:
        return ImitationConfig(setup=self.train_setup, target=target, iterations=self.iterations,
                               steps_per_iteration=self.steps_per_iteration,
                               expert_safe_distance_m=self.expert_safe_distance_m,
                               env_overrides=dict(self.imitation_env_overrides))

    def check(self) -> str:
        """What can fail before any work: the output folder, the tracker, the targets, the weights the hardening
        starts from, a race of other settings in --out. Returns the tracker, resolved."""
        check_writable(self.out)
        tracker = home.resolve_tracker(self.tracker)
        model_path(tracker)
        for spec in self.targets:
            check_target(spec)
        self.imitation_config(self.hardening_targets([])).init_spec()
        saved = _read_json(Path(self.out) / RACE_FILE)
        if saved is not None:
            old = {k: v for k, v in saved.get("settings", {}).items() if k not in FREE_SETTINGS}
            new = {k: v for k, v in self.settings().items() if k not in FREE_SETTINGS}
            differ = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
            if differ:
                changes = ", ".join(f"{k}: {old.get(k)!r} -> {new.get(k)!r}" for k in differ)
                raise RunExistsError(f"{self.out} holds an arms race with other settings ({changes}); rerun it with "
                                     "its own settings to continue it (other --rounds are fine), or choose another "
                                     "--out")
        return tracker


def check_target(spec: str) -> str:
    """``spec`` resolved, or a :class:`ConfigError` if it names no target a mix can hold."""
    resolved = home.resolve_target(spec)
    if resolved not in SCRIPTED_TARGETS and not Path(resolved).exists() and ":" not in resolved:
        raise ConfigError(f"--targets {spec}: no such target (not a file or folder here, a target in "
                          f"{home.targets_dir()}, nor one of {sorted(SCRIPTED_TARGETS)})")
    if make_target(resolved) is None:
        raise ConfigError(f"--targets {spec}: the level's own target is in every mix already")
    return resolved


def _read_json(path: Path) -> dict | None:
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path} is not valid JSON ({exc}); delete it to redo that step") from exc


def _kept(path: Path, expected: dict, tracker: str) -> dict | None:
    """The result in ``path`` if it has the ``expected`` settings and is newer than the tracker's model."""
    saved = _read_json(path)
    if saved is None or any(saved.get(k) != v for k, v in expected.items()):
        return None
    return saved if path.stat().st_mtime_ns >= model_path(tracker).stat().st_mtime_ns else None


def best_response(command: ArmsRaceCommand, tracker: str, folder: Path, progress: bool = True) -> dict:
    """Step 1 of a round: ``folder/exploit.json``, kept if it is this step's."""
    expected = {"tracker": tracker, "method": "search", "train_setup": command.train_setup,
                "eval_setup": command.eval_setup, "episodes": command.episodes,
                "search": command.search_command(tracker, folder).settings(), "generations": command.generations}
    kept = _kept(folder / "exploit.json", expected, tracker)
    if kept is not None:
        return kept
    return exploitability(command.exploit_command(tracker, folder), progress=progress)


def plain_tracking(command: ArmsRaceCommand, tracker: str, folder: Path, progress: bool = True) -> dict:
    """Step 2 of a round: the tracker against the test level's own target, ``folder/plain.json``, kept if it is
    this step's."""
    settings = {"tracker": tracker, "setup": command.eval_setup, "target": "setup", "episodes": command.episodes,
                "seed_start": EVAL_SEED_START}
    path = folder / "plain.json"
    kept = _kept(path, settings, tracker)
    if kept is not None:
        return kept
    result = evaluate(tracker, command.eval_setup, episodes=command.episodes, seed_start=EVAL_SEED_START,
                      processes=command.processes, progress=progress)
    lost = sum(bool(e["lost"]) for e in result["per_episode"])
    plain = {**settings, "lost": lost, "lost_rate": lost / command.episodes,
             "lost_rate_ci95": list(wilson_ci95(lost, command.episodes)),
             "steps_per_episode": result["steps_per_episode"], "per_episode": result["per_episode"]}
    write_json_atomic(path, plain)
    return plain


def _csv_cell(row: dict, key: str, index: int | None = None):
    value = row.get(key)
    if value is not None and index is not None:
        value = value[index]
    return "" if value is None else value


def _write(out: Path, race: dict) -> None:
    rows = []
    for row in race["rounds"]:
        rows.append([row["round"], int(row["final"]), row["tracker"], _csv_cell(row, "exploitability"),
                     _csv_cell(row, "exploitability_ci95", 0), _csv_cell(row, "exploitability_ci95", 1),
                     _csv_cell(row, "plain_lost_rate"), _csv_cell(row, "plain_lost_rate_ci95", 0),
                     _csv_cell(row, "plain_lost_rate_ci95", 1), _csv_cell(row, "target"),
                     _csv_cell(row, "search_env_steps"), _csv_cell(row, "hardened"),
                     _csv_cell(row, "imitation_env_steps")])
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    writer.writerows(rows)
    write_json_atomic(out / RACE_FILE, race)
    write_text_atomic(out / "race.csv", buffer.getvalue())
    write_text_atomic(out / "race.md", summary_table(race) + "\n")


def _rate(row: dict, key: str) -> str:
    if row.get(key) is None:
        return "pending"
    low, high = row[f"{key}_ci95"]
    return f"{row[key]:.2f} ({low:.2f}-{high:.2f})"


def summary_table(race: dict) -> str:
    """A Markdown table of the race: per round, the tracker measured, its exploitability and its lost rate against
    the level's own target, each with its 95 % Wilson interval."""
    lines = ["| round | tracker | exploitability (95 % CI) | plain lost rate (95 % CI) |", "|---|---|---|---|"]
    for row in race["rounds"]:
        label = f"{row['round']} (final)" if row["final"] else str(row["round"])
        lines.append(f"| {label} | {row['tracker']} | {_rate(row, 'exploitability')} | "
                     f"{_rate(row, 'plain_lost_rate')} |")
    return "\n".join(lines)


def arms_race(command: ArmsRaceCommand, progress: bool = True) -> dict:
    """Run (or continue) the race; returns what ``OUT/race.json`` holds."""
    tracker = command.check()
    out = Path(command.out)
    race: dict = {"settings": command.settings(), "done": False, "rounds": []}
    found: list[str] = []
    for i in range(1, command.rounds + 2):
        folder = out / f"round_{i}"
        final = i == command.rounds + 1
        row: dict = {"round": i, "final": final, "tracker": tracker}
        race["rounds"].append(row)
        exploit = best_response(command, tracker, folder, progress)
        row.update(exploitability=exploit["exploitability"], exploitability_ci95=exploit["exploitability_ci95"],
                   lost=exploit["lost"], episodes=exploit["episodes"], target=exploit["target"],
                   search_env_steps=exploit["budget_env_steps"])
        _write(out, race)
        plain = plain_tracking(command, tracker, folder, progress)
        row.update(plain_lost_rate=plain["lost_rate"], plain_lost_rate_ci95=plain["lost_rate_ci95"])
        _write(out, race)
        if final:
            break
        found.append(exploit["target"])
        mix = command.hardening_targets(found)
        hardened = folder / "tracker"
        imitate(command.imitation_config(mix), hardened, progress=progress)
        row.update(hardened=str(hardened), hardening_target=mix,
                   imitation_env_steps=load_state(hardened)["env_steps"])
        _write(out, race)
        tracker = str(hardened)
    race["done"] = True
    _write(out, race)
    return race


def main(argv: list[str] | None = None) -> int:
    def body(args: list[str]) -> int:
        command = parse(ArmsRaceCommand, args, PROG)
        out = Path(command.out)
        # a race that fails before its first search generation (no Vulkan device) leaves no folder
        with removed_if_unused(out, used=lambda: (out / "round_1" / "search" / "state.json").exists()):
            race = arms_race(command, progress=not command.quiet)
        info(summary_table(race))
        info(f"{PROG}: wrote {out / RACE_FILE}, {out / 'race.csv'} and {out / 'race.md'}")
        return 0

    return run_main(PROG, body, argv)


if __name__ == "__main__":
    sys.exit(main())

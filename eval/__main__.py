"""``python -m eval``: evaluate trackers (``run``), reproduce the paper's tables
(``tables``), play every tracker against every target (``matrix``), the newcomer's
quick look at the shipped trackers (``demo``), score a tracker on the benchmark
protocol (``benchmark``, ``compare``, ``leaderboard``: docs/benchmark.md), or record a
tracker's episodes as a dataset (``record``: docs/datasets.md). Examples::

    python -m eval run --tracker setup1_discrete_td --setup setup2 --videos 2 --out results/td_setup2
    python -m eval run --tracker passive --setup obstacles --target runs/adversary/model.zip
    python -m eval tables --episodes 100 --processes 2 --out results/tables
    python -m eval matrix --trackers trackers/setup1_discrete_td passive --targets setup1 setup2 targets/adversary
    python -m eval demo
    python -m eval benchmark --tracker setup1_discrete_td --out results/benchmark/setup1_discrete_td
    python -m eval compare results/benchmark/setup1_discrete_td results/benchmark/privileged
    python -m eval record --tracker privileged --setup crowd_train --episodes 100 --format minari --out datasets
    .venv-compat/lerobot/bin/python -m eval record --tracker privileged --setup crowd_train --format lerobot --out ds

A bare tracker or target name (``setup1_discrete_td``) names a shipped one, found through
:mod:`pz_activetrack.tools.home`. What can be checked (the output folder, every tracker and
target) is checked before the first episode, so that a bad argument writes nothing.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import tyro

from pz_activetrack.envs.setups import LADDER, SETUPS, TEAMS
from pz_activetrack.exceptions import ConfigError, RunNotFoundError
from pz_activetrack.policies.targets import make_target, target_env_kwargs, target_label
from pz_activetrack.tools import home
from pz_activetrack.tools.atomic import write_json_atomic
from pz_activetrack.tools.cli import OutputOptions, check_writable, check_writable_file, info, parse, run_main
from pz_activetrack.tools.runs import git_commit
from train.config import ActionTypeName, SetupName

from .baselines import VISUAL_ALGORITHMS
from .benchmark import run_benchmark
from .matrix import build_matrix
from .matrix import to_markdown as matrix_markdown
from .plots import plot_errors, plot_trajectory
from .record import DATASET_SEED_START, RecordSpec
from .record_lerobot import record_lerobot
from .record_minari import record_minari
from .runner import BASELINES, EVAL_SEED_START, evaluate, learned_tracker_model, training_setup
from .scorecard import compare, leaderboard, load_card
from .tables import REWARDS, TABLES, build_tables, to_markdown
from .teams import build_team_table
from .teams import to_markdown as team_markdown
from .video import record_episode

PROG = "python -m eval"
# The demo's rows: the shipped trackers and the fast baselines (the OpenCV trackers take
# ~35 ms a step on a CPU, minutes per table; `eval tables` has them).
DEMO_ROWS = (*REWARDS, "random", "privileged", "passive")
LADDER_BASELINES = ("random", "privileged", "passive", "csrt")
DESCRIPTION = ("Evaluate trackers with the paper's metrics: run (one tracker, one setup or target), tables (the "
               "paper's Tables II-VI), matrix (trackers x targets), ladder (trackers x the ladder's levels), demo "
               "(the shipped setup-1 trackers); benchmark (a score card on protocol v1), compare (two score cards), "
               "leaderboard (a table of score cards); record (a tracker's episodes as a dataset).")
TableName = Literal[tuple(TABLES)]  # type: ignore[valid-type]
TableRowName = Literal[(*REWARDS, *BASELINES)]  # type: ignore[valid-type]
TeamSetupName = Literal[tuple(TEAMS)]  # type: ignore[valid-type]
# dataset formats: the writer of each (lerobot: in its own venv, .venv-compat/lerobot; docs/datasets.md)
RECORDERS = {"minari": record_minari, "lerobot": record_lerobot}
RecordFormat = Literal[tuple(RECORDERS)]  # type: ignore[valid-type]


@dataclass(frozen=True)
class Episodes(OutputOptions):
    """Options shared by every subcommand."""

    episodes: int = 100
    """episodes per tracker (or per cell)"""
    processes: int = 1
    """worker processes (the results do not depend on it)"""
    seed_start: int = EVAL_SEED_START
    """seed of the first episode (episode i uses seed_start + i; default: the evaluation seeds)"""
    max_cycles: int | None = None
    """shorter episodes, for quick checks (None: the setup's 1000)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.episodes < 1:
            raise ConfigError(f"--episodes must be >= 1, got {self.episodes}")
        if self.processes < 1:
            raise ConfigError(f"--processes must be >= 1, got {self.processes}")
        if self.max_cycles is not None and self.max_cycles < 1:
            raise ConfigError(f"--max-cycles must be >= 1, got {self.max_cycles}")

    def overrides(self) -> dict | None:
        return {"max_cycles": self.max_cycles} if self.max_cycles else None


@dataclass(frozen=True)
class Run(Episodes):
    """One tracker against one setup or target, with optional videos and plots."""

    tracker: str = field(kw_only=True)
    """a shipped tracker's NAME, a run folder, a model.zip, or a baseline: random, privileged, passive, csrt, kcf"""
    setup: SetupName | None = None
    """world and default target (None: the tracker's training setup)"""
    target: str | None = None
    """target instead of the setup's: a scripted name, module:Class, a shipped target's NAME, or a saved
    model.zip (or its folder)"""
    action_type: ActionTypeName = "discrete"
    """action space of a baseline (learned trackers use their own)"""
    videos: int = 0
    """MP4 + trajectory and error plots of the N worst episodes (fewest steps, then largest distance error)"""
    video_seeds: tuple[int, ...] = ()
    """MP4 + plots of these seeds too"""
    out: Path | None = None
    """output folder for result.json and the media"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if (self.videos or self.video_seeds) and self.out is None:
            raise ConfigError("--videos / --video-seeds need --out (the folder for the MP4 and PNG files)")


@dataclass(frozen=True)
class Tables(Episodes):
    """The paper's Tables II-VI (+ the discrete agent on the obstacle setup) with the baselines."""

    trackers: Path | None = None
    """folder of shipped trackers (None: the home's, see pz_activetrack.tools.home)"""
    tables: tuple[TableName, ...] | None = None
    """only these tables, e.g. II III (None: all)"""
    rows: tuple[TableRowName, ...] | None = None
    """only these rows, e.g. negative hint td privileged (None: every reward and baseline)"""
    resume: bool = False
    """keep the rows already in OUT/tables.json made with the same episodes and seeds"""
    seeds: tuple[int, ...] | None = None
    """training seeds: each reward's row is TRACKERS/setup1_<action>_<reward>_seed<k> for these k, the mean
    over seeds with a CI over seeds (None: one tracker TRACKERS/setup1_<action>_<reward> per row)"""
    seed_episodes: int | None = None
    """episodes for the seeds after the first (None: --episodes)"""
    reuse_baselines: tuple[Path, ...] = ()
    """tables.json files whose baseline rows (same episodes and seeds) are taken as they are"""
    out: Path = Path("results/tables")
    """output folder"""


@dataclass(frozen=True)
class Matrix(Episodes):
    """Every tracker against every target (scripted setups, learned targets)."""

    trackers: tuple[str, ...] = ()
    """tracker specs (shipped names, folders, model.zip files, baselines)"""
    targets: tuple[str, ...] = ("setup1", "setup2", "obstacles")
    """columns: setup names, or target specs (e.g. a shipped target's name, a model.zip) played in
    --target-setup"""
    target_setup: SetupName = "setup1"
    """world for the targets that are not setups"""
    baseline_action_type: ActionTypeName = "discrete"
    """action space of the baselines"""
    reuse: tuple[Path, ...] = ()
    """tables.json / matrix.json files whose cells (same episodes and seeds) are reused"""
    out: Path = Path("results/matrix")
    """output folder"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.trackers:
            raise ConfigError("--trackers needs at least one tracker spec")


@dataclass(frozen=True)
class Ladder(Episodes):
    """The ladder's levels against every shipped tracker and the baselines, in one table (resumable)."""

    trackers: tuple[str, ...] = ()
    """tracker specs (default: every folder of --trackers-dir, then the privileged, passive and OpenCV
    baselines)"""
    trackers_dir: Path | None = None
    """folder of shipped trackers used when --trackers is not given (None: the home's, see
    pz_activetrack.tools.home)"""
    levels: tuple[SetupName, ...] = LADDER
    """columns: setup names (default: the ladder's levels, test splits)"""
    baseline_action_type: ActionTypeName = "continuous"
    """action space of the baselines"""
    visual_episodes: int | None = None
    """episodes per cell for the OpenCV baselines (csrt, kcf: 30-40 ms per step on a CPU), marked in
    the table (None: --episodes)"""
    out: Path = Path("results/ladder")
    """output folder; cells already there (same tracker model, level, episodes, seeds) are kept"""
    reuse: tuple[Path, ...] = ()
    """matrix.json (or tables.json) files of earlier runs whose cells to keep too (same tracker model, level,
    episodes, seeds), e.g. one level run on its own"""
    cached_only: bool = False
    """compute no cell: write the table of the cells in --out and --reuse, the others shown as "-" (the
    table of a long run while it goes on, or after it was stopped)"""

    def tracker_specs(self) -> list[str]:
        if self.trackers:
            return list(self.trackers)
        folder = self.trackers_dir or home.trackers_dir()
        shipped = sorted(str(p.parent) for p in folder.glob("*/model.zip"))
        return [*shipped, *LADDER_BASELINES]


@dataclass(frozen=True)
class Teams(Episodes):
    """Teams of trackers (one shared tracker spec) against the team setups' scripted targets."""

    trackers: tuple[str, ...] = ("random", "privileged", "passive")
    """tracker specs, each driving every tracker of a team"""
    setups: tuple[TeamSetupName, ...] = tuple(TEAMS)
    """team setups (columns)"""
    baseline_action_type: ActionTypeName = "continuous"
    """action space of the baselines"""
    out: Path = Path("results/teams")
    """output folder; cells already there (same tracker model, setup, episodes, seeds) are kept"""


@dataclass(frozen=True)
class Demo(Episodes):
    """The shipped setup-1 trackers and the fast baselines on setup 1: Tables II and III and one video."""

    episodes: int = 5
    """episodes per tracker"""
    trackers: Path | None = None
    """folder of shipped trackers (None: the home's, see pz_activetrack.tools.home)"""
    video_tracker: str = "setup1_discrete_td"
    """which shipped tracker to film"""
    out: Path = Path("demo_output")
    """output folder"""


@dataclass(frozen=True)
class Benchmark(OutputOptions):
    """Score a tracker on the benchmark protocol v1 (every level, 100 episodes each, the evaluation seeds):
    OUT/scorecard.json, scorecard.md and plots (docs/benchmark.md)."""

    tracker: str = field(kw_only=True)
    """a shipped tracker's NAME, a run folder, a model.zip, a torch export, a baseline (random, privileged,
    passive, csrt, kcf) or module:Class"""
    out: Path = field(kw_only=True)
    """output folder; levels already there (same tracker, level, seeds) are kept"""
    episodes: int | None = None
    """episodes per level (None: the protocol's 100); cards compare only with cards of the same count"""
    quick: tyro.conf.FlagCreatePairsOff[bool] = False
    """3 episodes per level, for development: the card is marked quick and compares with none"""
    processes: int = 1
    """worker processes (the results do not depend on it)"""
    action_type: ActionTypeName = "continuous"
    """action space of a baseline (learned trackers and module:Class trackers choose their own)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.episodes is not None and self.episodes < 1:
            raise ConfigError(f"--episodes must be >= 1, got {self.episodes}")
        if self.processes < 1:
            raise ConfigError(f"--processes must be >= 1, got {self.processes}")
        if self.quick and self.episodes is not None:
            raise ConfigError("--quick plays 3 episodes a level; it takes no --episodes")


@dataclass(frozen=True)
class Compare(OutputOptions):
    """The probability that tracker A beats tracker B (two score cards of the same protocol, seeds and levels)."""

    cards: tyro.conf.Positional[tuple[Path, Path]] = field(kw_only=True)
    """A and B: score-card folders or scorecard.json files"""
    out: Path | None = None
    """JSON file for the comparison (None: printed only)"""


@dataclass(frozen=True)
class LeaderboardCommand(OutputOptions):
    """A Markdown table of score cards (same protocol, seeds and levels, no --quick ones) and its plots."""

    cards: tyro.conf.Positional[tuple[Path, ...]] = field(kw_only=True)
    """score-card folders or scorecard.json files"""
    out: Path = Path("docs/leaderboard.md")
    """the Markdown file; the plots go beside it (<stem>_aggregates.png, <stem>_profile.png)"""
    expected: tuple[str, ...] = ()
    """names of the trackers the board is meant to have: those without a card are listed as not scored yet"""
    command: str | None = None
    """the command that made the page, shown on it"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.cards:
            raise ConfigError("give at least one score card")


@dataclass(frozen=True)
class Record(OutputOptions):
    """Record a tracker's episodes as a dataset for offline learning: its images, actions and rewards, and the
    ground truth of every frame (docs/datasets.md)."""

    tracker: str = field(kw_only=True)
    """a shipped tracker's NAME, a run folder, a model.zip, or a baseline: random, privileged, passive, csrt, kcf"""
    out: Path = field(kw_only=True)
    """datasets root (minari: the folder MINARI_DATASETS_PATH names when loading); the dataset is a folder in it
    (lerobot: LeRobotDataset's root)"""
    format: RecordFormat = "minari"
    """dataset format (lerobot runs in its own venv: scripts/compat.sh lerobot, then .venv-compat/lerobot/bin/python)"""
    setup: SetupName | None = None
    """world and default target (None: the tracker's training setup); one tracker and one target, no team setup"""
    target: str | None = None
    """target instead of the setup's (as in eval run)"""
    action_type: ActionTypeName = "discrete"
    """action space of a baseline (learned trackers use their own)"""
    episodes: int = 10
    """episodes to record"""
    seed_start: int = DATASET_SEED_START
    """seed of the first episode (episode i uses seed_start + i; default: above every training and eval seed)"""
    max_cycles: int | None = None
    """shorter episodes (None: the setup's 1000)"""
    name: str | None = None
    """dataset name (default <setup>-<tracker>[-<target>]); -v0 is appended unless it ends in -v<version>"""
    overwrite: tyro.conf.FlagCreatePairsOff[bool] = False
    """replace a dataset of the same name in --out"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.max_cycles is not None and self.max_cycles < 1:
            raise ConfigError(f"--max-cycles must be >= 1, got {self.max_cycles}")


Command = (Annotated[Run, tyro.conf.subcommand("run")] | Annotated[Tables, tyro.conf.subcommand("tables")]
           | Annotated[Matrix, tyro.conf.subcommand("matrix")] | Annotated[Ladder, tyro.conf.subcommand("ladder")]
           | Annotated[Teams, tyro.conf.subcommand("teams")] | Annotated[Demo, tyro.conf.subcommand("demo")]
           | Annotated[Benchmark, tyro.conf.subcommand("benchmark")]
           | Annotated[Compare, tyro.conf.subcommand("compare")]
           | Annotated[LeaderboardCommand, tyro.conf.subcommand("leaderboard")]
           | Annotated[Record, tyro.conf.subcommand("record")])


def main(argv: list[str] | None = None) -> int:
    def body(args: list[str]) -> int:
        command = parse(Command, args, PROG, description=DESCRIPTION)
        if isinstance(command, Run):
            return _run(command)
        if isinstance(command, Matrix):
            return _matrix(command)
        if isinstance(command, Ladder):
            return _ladder(command)
        if isinstance(command, Teams):
            return _teams(command)
        if isinstance(command, Tables):
            return _tables(command)
        if isinstance(command, Benchmark):
            return _benchmark(command)
        if isinstance(command, Compare):
            return _compare(command)
        if isinstance(command, LeaderboardCommand):
            return _leaderboard(command)
        if isinstance(command, Record):
            return _record(command)
        return _demo(command)

    return run_main(PROG, body, argv)


def benchmark_main(argv: list[str] | None = None) -> int:
    """``pz-activetrack-benchmark``: ``python -m eval benchmark`` as a console script of its own."""
    return run_main(PROG, lambda args: _benchmark(parse(Benchmark, args, f"{PROG} benchmark")), argv)


def _benchmark(c: Benchmark) -> int:
    card = run_benchmark(c.tracker, c.out, c.episodes, c.quick, c.processes, c.action_type)
    agg = card["aggregates"]
    low, high = agg["iqm_ci95"]
    info(f"{card['tracker']['name']}: tracking rate IQM {agg['iqm']:.3f} [{low:.3f}, {high:.3f}], mean "
         f"{agg['mean']:.3f}, mean success rate {agg['success_rate_mean']:.3f}"
         + (" (--quick: not comparable)" if c.quick else ""))
    info(f"written: {c.out}/scorecard.json, scorecard.md and plots ({card['wall_s']} s of episodes)")
    return 0


def _compare(c: Compare) -> int:
    a, b = (load_card(path) for path in c.cards)
    if c.out:
        check_writable_file(c.out)
    result = compare(a, b)
    low, high = result["probability_of_improvement_ci95"]
    line = (f"P({result['a_tracker']} > {result['b_tracker']}) = {result['probability_of_improvement']:.3f} "
            f"[{low:.3f}, {high:.3f}] (tracking rate; IQM {result['a_aggregates']['iqm']:.3f} vs "
            f"{result['b_aggregates']['iqm']:.3f})")
    if c.out:
        write_json_atomic(c.out, result)
        info(line)
    else:
        print(line)  # the result itself: it goes nowhere else
    return 0


def _leaderboard(c: LeaderboardCommand) -> int:
    cards = [load_card(path) for path in c.cards]
    check_writable_file(c.out)
    leaderboard(cards, c.out, c.expected, c.command)
    info(f"written: {c.out} and its plots")
    return 0


def _record(c: Record) -> int:
    tracker, target = _tracker(c.tracker), _target(c.target)
    overrides = {"max_cycles": c.max_cycles} if c.max_cycles else {}
    spec = RecordSpec(tracker, c.setup or training_setup(tracker), target, c.action_type, c.episodes, c.seed_start,
                      overrides)
    shared = spec.shared_seeds()
    if shared:
        info(f"note: seeds {spec.seeds.start}-{spec.seeds.stop - 1} are also {' and '.join(shared)} seeds")
    result = RECORDERS[c.format](spec, c.out, c.name, c.overwrite, progress=True)
    load = result.get("load") or f"MINARI_DATASETS_PATH={c.out} and minari.load_dataset({result['dataset_id']!r})"
    info(f"written: {result['path']} ({result['episodes']} episodes, {result['steps']} steps, "
         f"{result['size_bytes'] / 1e6:.1f} MB, {result['wall_s']} s); load it with {load}")
    return 0


def _run(c: Run) -> int:
    tracker, target = _tracker(c.tracker), _target(c.target)
    if c.out:
        check_writable(c.out)
    setup = c.setup or training_setup(tracker)
    result = evaluate(tracker, setup, c.episodes, c.seed_start, c.processes, c.action_type, c.overrides(), target,
                      progress=True)
    worst = sorted(result["per_episode"], key=lambda e: (e["steps"], -e["distance_error_m"]))[: c.videos]
    seeds = list(dict.fromkeys([e["seed"] for e in worst] + list(c.video_seeds)))
    if seeds:
        result["media"] = _media(tracker, setup, seeds, c.out, c.action_type, c.overrides(), target)
    summary = json.dumps({k: v for k, v in result.items() if k != "per_episode"}, indent=2)
    if c.out:
        write_json_atomic(c.out / "result.json", result)
        info(summary)
    else:
        print(summary)  # the result itself: it goes nowhere else
    return 0


def _matrix(c: Matrix) -> int:
    trackers = [_tracker(t) for t in c.trackers]
    targets = [t if t in SETUPS else _target(t) for t in c.targets]
    _check_reuse(c.reuse)
    check_writable(c.out)
    cells = build_matrix(trackers, targets, c.episodes, c.processes, c.seed_start, c.target_setup,
                         c.baseline_action_type, c.overrides(), list(c.reuse), c.out)
    info(matrix_markdown(cells, c.episodes))
    info(f"written: {c.out}/matrix.md, matrix.csv, matrix.json")
    return 0


def _check_reuse(paths: tuple[Path, ...]) -> None:
    """Each ``--reuse`` file exists and is JSON, before any evaluation."""
    for path in paths:
        if not path.is_file():
            raise RunNotFoundError(f"--reuse {path}: no such file (a tables.json or matrix.json)")
        try:
            json.loads(path.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ConfigError(f"--reuse {path} is not valid JSON ({exc}); pass a tables.json or matrix.json") from None


def _ladder(c: Ladder) -> int:
    trackers = [_tracker(t) for t in c.tracker_specs()]
    _check_reuse(c.reuse)
    check_writable(c.out)
    own = c.out / "matrix.json"
    slow = {t: c.visual_episodes for t in trackers if t in VISUAL_ALGORITHMS and c.visual_episodes}
    reuse = [own] if own.is_file() else []
    build_matrix(trackers, list(c.levels), c.episodes, c.processes, c.seed_start, "setup1",
                 c.baseline_action_type, c.overrides(), [*reuse, *c.reuse], c.out,
                 tracker_episodes=slow, compute=not c.cached_only)
    info((c.out / "matrix.md").read_text())  # every row and column, also those without a cell
    info(f"written: {c.out}/matrix.md, matrix.csv, matrix.json")
    return 0


def _teams(c: Teams) -> int:
    trackers = [_tracker(t) for t in c.trackers]
    check_writable(c.out)
    cells = build_team_table(trackers, list(c.setups), c.episodes, c.seed_start, c.baseline_action_type,
                             c.overrides(), c.out)
    info(team_markdown(cells, c.episodes))
    info(f"written: {c.out}/teams.md, teams.json")
    return 0


def _tables(c: Tables) -> int:
    trackers = c.trackers or home.trackers_dir()
    tables = list(c.tables) if c.tables else None
    seeds = list(c.seeds) if c.seeds else None
    rows_wanted = list(c.rows) if c.rows else None
    rewards = [r for r in REWARDS if rows_wanted is None or r in rows_wanted]
    home.require_shipped(trackers, _table_trackers(tables or list(TABLES), seeds, rewards))
    for path in c.reuse_baselines:
        if not path.is_file():
            raise RunNotFoundError(f"--reuse-baselines {path}: no such file (a tables.json)")
    check_writable(c.out)
    rows = build_tables(trackers, c.episodes, c.processes, c.seed_start, c.overrides(), tables, c.out,
                        resume=c.resume, seeds=seeds, seed_episodes=c.seed_episodes,
                        reuse_baselines=list(c.reuse_baselines), only_rows=rows_wanted)
    info(to_markdown(rows, c.episodes, git_commit()))
    info(f"written: {c.out}/tables.md, tables.csv, tables.json")
    return 0


def _demo(c: Demo) -> int:
    trackers = c.trackers or home.trackers_dir()
    home.require_shipped(trackers, [*_table_trackers(["II", "III"]), c.video_tracker])
    check_writable(c.out)
    rows = build_tables(trackers, c.episodes, c.processes, c.seed_start, c.overrides(), ["II", "III"], c.out,
                        only_rows=list(DEMO_ROWS))
    media = _media(str(trackers / c.video_tracker), "setup1", [c.seed_start], c.out, "discrete", c.overrides(),
                   None)
    write_json_atomic(c.out / "video.json", media[0])
    info(to_markdown(rows, c.episodes, git_commit()))
    info(f"written: {c.out}/tables.md (+ .csv, .json), {media[0]['video']} (+ video.json) and its "
         "trajectory/error plots")
    return 0


def _table_trackers(tables: list[str], seeds: list[int] | None = None, rewards=REWARDS) -> list[str]:
    """The shipped trackers the rows of ``tables`` evaluate (one per training seed with ``seeds``)."""
    stems = [f"setup1_{TABLES[t][1]}_{reward}" for t in tables for reward in rewards]
    if seeds:
        stems = [f"{stem}_seed{k}" for stem in stems for k in seeds]
    return list(dict.fromkeys(stems))


def _tracker(spec: str) -> str:
    """A tracker spec with a shipped name resolved, checked to name a baseline or a saved tracker."""
    if spec in BASELINES:
        return spec
    resolved = home.resolve_tracker(spec)
    try:
        learned_tracker_model(resolved)
    except RunNotFoundError as exc:
        names = home.shipped(home.trackers_dir())
        raise RunNotFoundError(f"{exc}; shipped trackers: {', '.join(names) or 'none'}") from None
    return resolved


def _target(spec: str | None) -> str | None:
    """A target spec with a shipped name resolved, checked by building it once (an unknown
    name or module, or an unreadable model, fails here rather than in a worker)."""
    resolved = home.resolve_target(spec)
    make_target(resolved)
    target_env_kwargs(resolved)
    return resolved


def _media(tracker, setup, seeds, out: Path, action_type, overrides, target) -> list[dict]:
    media = []
    for seed in seeds:
        stem = out / f"{Path(tracker).name}_{setup}_seed{seed}"
        episode = record_episode(tracker, setup, seed, f"{stem}.mp4", action_type, overrides, target, progress=True)
        trace = episode.pop("trace")
        against = setup if target is None else f"{target_label(target)} (in {setup})"
        title = f"{Path(tracker).name} vs {against}, seed {seed}: {episode['steps']} steps"
        plot_trajectory(trace, f"{stem}_trajectory.png", title)
        plot_errors(trace, f"{stem}_errors.png", title)
        media.append({**episode, "trajectory_png": f"{stem}_trajectory.png", "errors_png": f"{stem}_errors.png"})
    return media


if __name__ == "__main__":
    sys.exit(main())

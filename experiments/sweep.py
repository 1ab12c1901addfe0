"""The paper's gamma selection: ``python -m experiments.sweep``.

For every (action type, reward) and every gamma of the grid (paper:
0.01, 0.25, 0.5, 0.75, 0.99), train a tracker on setup 1 with the given budget, then
validate it deterministically on ``--val-episodes`` episodes with validation seeds
(disjoint from training and evaluation seeds). The chosen gamma maximises the mean
steps per episode, ties broken by the lower mean distance error. Results are written
after every run to ``OUT/results.json`` and ``OUT/results.md`` (atomically); finished
runs are skipped when the command is run again, so an interrupted sweep resumes.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from eval.runner import VALIDATION_SEED_START, evaluate_run
from pz_activetrack.config import ACTION_TYPES, REWARD_TYPES
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.tools.atomic import write_json_atomic, write_text_atomic
from pz_activetrack.tools.cli import OutputOptions, check_writable, info, parse, removed_if_unused, run_main
from train.config import DEFAULTS_FILE, PAPER_GAMMA_GRID, ActionTypeName, RewardName, TrainConfig
from train.run import train

PROG = "python -m experiments.sweep"


def choose(results: list[dict]) -> dict:
    """Chosen gamma per (action type, reward): most steps, then least distance error."""
    chosen = {}
    for r in results:
        key = f"{r['action_type']}/{r['reward']}"
        best = chosen.get(key)
        if best is None or (r["steps_per_episode"], -r["distance_error_m"]) > (
                best["steps_per_episode"], -best["distance_error_m"]):
            chosen[key] = r
    return {k: {"gamma": v["gamma"], "steps_per_episode": v["steps_per_episode"],
                "distance_error_m": v["distance_error_m"], "run": v["run"]} for k, v in chosen.items()}


def to_markdown(results: list[dict], chosen: dict, budget: str) -> str:
    lines = [f"Gamma sweep on setup 1 ({budget}); validation: mean steps per episode / mean distance error (m).",
             "", "| action type | reward | " + " | ".join(f"gamma {g}" for g in PAPER_GAMMA_GRID) + " | chosen |",
             "|---|---|" + "---|" * (len(PAPER_GAMMA_GRID) + 1)]
    by_key = {(r["action_type"], r["reward"], r["gamma"]): r for r in results}
    for action_type, reward in itertools.product(ACTION_TYPES, REWARD_TYPES):
        cells = []
        for g in PAPER_GAMMA_GRID:
            r = by_key.get((action_type, reward, g))
            cells.append(f"{r['steps_per_episode']:.0f} / {r['distance_error_m']:.3f}" if r else "-")
        pick = chosen.get(f"{action_type}/{reward}")
        if any(c != "-" for c in cells):
            chosen_gamma = pick["gamma"] if pick else "-"
            lines.append(f"| {action_type} | {reward} | " + " | ".join(cells) + f" | {chosen_gamma} |")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class SweepConfig(OutputOptions):
    """The paper's gamma selection: train on setup 1 for every (action type, reward, gamma), validate each
    tracker, choose the gamma with the most steps per episode, then the least distance error."""

    out: Path = Path("runs/gamma_sweep")
    """output folder (results.json / results.md; finished runs are skipped when run again)"""
    action_types: tuple[ActionTypeName, ...] = ACTION_TYPES
    """action types to sweep"""
    rewards: tuple[RewardName, ...] = REWARD_TYPES
    """rewards to sweep"""
    gammas: tuple[float, ...] = PAPER_GAMMA_GRID
    """discount factors to try [paper]"""
    episodes: int = 100
    """training budget in episodes [paper: 100]"""
    timesteps: int | None = None
    """training budget in env steps instead (None: use episodes)"""
    val_episodes: int = 10
    """validation episodes per run (validation seeds, disjoint from training and evaluation)"""
    seed: int = 0
    """training seed"""
    merge: tuple[Path, ...] = ()
    """results.json files of other sweep folders to take finished runs from (e.g. the other action type,
    swept side by side into its own folder); merged into OUT/results.json"""
    write_defaults: bool = False
    """write the chosen gammas into train/defaults.json, the defaults of python -m train when --gamma is not
    given (needs every action type and reward swept; the default budget there is left as it is)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        for gamma in self.gammas:  # the runs' own checks, before the first run
            TrainConfig(gamma=gamma, episodes=self.episodes, timesteps=self.timesteps, seed=self.seed)
        if self.val_episodes < 1:
            raise ConfigError(f"--val-episodes must be >= 1, got {self.val_episodes}")
        for path in self.merge:
            if not path.is_file():
                raise ConfigError(f"--merge {path}: no such file (give the results.json of a sweep folder)")


def main(argv: list[str] | None = None) -> int:
    def body(args: list[str]) -> int:
        c = parse(SweepConfig, args, PROG)
        check_writable(c.out)
        # a sweep that fails before its first training episode (no Vulkan device) leaves no folder
        with removed_if_unused(c.out, used=lambda: any(c.out.glob("*/episodes.csv"))):
            return sweep(c)

    return run_main(PROG, body, argv)


def sweep(args: SweepConfig) -> int:
    """Run (or resume) the sweep; prints and writes the table."""
    results_path = args.out / "results.json"
    results = json.loads(results_path.read_text())["results"] if results_path.exists() else []
    done = {(r["action_type"], r["reward"], r["gamma"]) for r in results}
    for path in args.merge:
        for r in json.loads(path.read_text())["results"]:
            if (r["action_type"], r["reward"], r["gamma"]) not in done:
                results.append(r)
                done.add((r["action_type"], r["reward"], r["gamma"]))
    budget = f"{args.timesteps} env steps" if args.timesteps else f"{args.episodes} episodes"
    for action_type, reward, gamma in itertools.product(args.action_types, args.rewards, args.gammas):
        if (action_type, reward, gamma) in done:
            continue
        run = args.out / f"{action_type}_{reward}_g{gamma}"
        cfg = dataclasses.replace(TrainConfig(), action_type=action_type, reward=reward, gamma=gamma,
                                  episodes=args.episodes, timesteps=args.timesteps, seed=args.seed)
        info(f"[sweep] {action_type} {reward} gamma={gamma} ({budget})")
        train(cfg, run, resume=(run / "checkpoints" / "last.zip").exists(), progress=False)
        val = evaluate_run(run, args.val_episodes, VALIDATION_SEED_START)
        results.append({"action_type": action_type, "reward": reward, "gamma": gamma, "run": str(run),
                        "budget": budget, **{k: val[k] for k in ("steps_per_episode", "distance_error_m",
                                                                  "angle_error_rad", "lost_rate")}})
        _write(args, results, budget)
    table = _write(args, results, budget)  # also when every run was done already
    info(table)
    if args.write_defaults:
        write_defaults(choose(results), results_path)
        info(f"written: {DEFAULTS_FILE}")
    return 0


def _write(args: SweepConfig, results: list[dict], budget: str) -> str:
    """Write OUT/results.json and OUT/results.md (atomically); returns the table."""
    chosen = choose(results)
    write_json_atomic(args.out / "results.json", {"budget": budget, "val_episodes": args.val_episodes,
                                                  "protocol": TrainConfig().protocol, "results": results,
                                                  "chosen": chosen})
    table = to_markdown(results, chosen, budget)
    write_text_atomic(args.out / "results.md", table)
    return table


def write_defaults(chosen: dict, sweep_results: Path, path: Path = DEFAULTS_FILE) -> dict:
    """Put the chosen gamma of every (action type, reward) into the training defaults file,
    keeping its budget, with the sweep's results file (its budget and protocol are in it);
    atomically, so an interrupted write leaves the old defaults."""
    defaults = json.loads(path.read_text())
    wanted = [f"{a}/{r}" for a, r in itertools.product(ACTION_TYPES, REWARD_TYPES)]
    missing = [k for k in wanted if k not in chosen]
    if missing:
        raise ConfigError(f"--write-defaults: no swept gamma for {', '.join(missing)}; sweep them into the same --out "
                          "or --merge the results.json of the folder that has them, then run again (finished runs "
                          "are kept)")
    defaults["gammas"] = {k: chosen[k]["gamma"] for k in wanted}
    defaults["sweep"] = str(sweep_results)
    write_json_atomic(path, defaults)
    return defaults


if __name__ == "__main__":
    sys.exit(main())

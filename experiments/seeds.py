"""Train the six paper trackers with several seeds: ``python -m experiments.seeds``.

For every (action type, reward) and seed, ``python -m train`` with its defaults (the
default protocol, the validated gamma, the default budget; only ``--seed`` set), into
``OUT/setup1_<action>_<reward>_seed<k>``: the seed-0 runs are exactly the bare
``python -m train --action-type A --reward R``. Finished runs are skipped and an
interrupted one resumes from its checkpoint; ``OUT/runs.json`` records each run's
training time. Evaluate them with ``python -m eval tables --trackers OUT --seeds 0 1 2``.
``--ship-to DIR`` then copies every finished run into ``DIR`` as a shipped tracker is
stored (the model without its optimizer state, its config, training log and learning
curve; :mod:`experiments.ship`), with no evaluation, so the tables can be made from the
committed copies.
"""

from __future__ import annotations

import itertools
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from pz_activetrack.config import ACTION_TYPES, REWARD_TYPES
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.tools.atomic import write_json_atomic
from pz_activetrack.tools.cli import OutputOptions, check_writable, info, parse, removed_if_unused, run_main
from train.config import ActionTypeName, RewardName, TrainConfig
from train.run import train

from .ship import copy_run

PROG = "python -m experiments.seeds"


def run_name(action_type: str, reward: str, seed: int) -> str:
    return f"setup1_{action_type}_{reward}_seed{seed}"


@dataclass(frozen=True)
class SeedsConfig(OutputOptions):
    """Train each (action type, reward) with each seed, with python -m train's defaults."""

    out: Path = Path("runs/seeds")
    """output folder (one run folder per tracker and seed, runs.json)"""
    seeds: tuple[int, ...] = (0, 1, 2)
    """training seeds"""
    action_types: tuple[ActionTypeName, ...] = ACTION_TYPES
    """action types"""
    rewards: tuple[RewardName, ...] = REWARD_TYPES
    """rewards"""
    torch_threads: int = 0
    """torch threads per training (0: one per core; 1 when other jobs share the cores)"""
    ship_to: Path | None = None
    """after training, copy every finished run here as a shipped tracker (no evaluation)"""
    gammas_from: Path | None = None
    """a training-defaults file laid out as train/defaults.json whose gammas to train with instead of today's
    defaults (results/tables_seeds/defaults.json: the gammas of the committed seed tables)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.gammas_from is not None:
            gammas = self.gammas()
            missing = [f"{a}/{r}" for a, r in itertools.product(self.action_types, self.rewards)
                       if f"{a}/{r}" not in gammas]
            if missing:
                raise ConfigError(f"--gammas-from {self.gammas_from} has no gamma for {', '.join(missing)}")

    def gammas(self) -> dict[str, float]:
        """The gamma per "action/reward" given by --gammas-from ({} without it: today's defaults)."""
        if self.gammas_from is None:
            return {}
        try:
            return dict(json.loads(self.gammas_from.read_text())["gammas"])
        except (OSError, ValueError, KeyError) as e:
            raise ConfigError(f"--gammas-from {self.gammas_from}: not a training-defaults file with a 'gammas' "
                              f"table ({e}); see train/defaults.json") from e


def main(argv: list[str] | None = None) -> int:
    return run_main(PROG, lambda args: train_seeds(parse(SeedsConfig, args, PROG)), argv)


def train_seeds(c: SeedsConfig) -> int:
    check_writable(c.out)
    log_path = c.out / "runs.json"
    gammas = c.gammas()
    for seed, action_type, reward in itertools.product(c.seeds, c.action_types, c.rewards):
        name = run_name(action_type, reward, seed)
        run = c.out / name
        if (run / "model.zip").exists():
            continue
        cfg = TrainConfig(action_type=action_type, reward=reward, seed=seed, torch_threads=c.torch_threads,
                          gamma=gammas.get(f"{action_type}/{reward}"))
        started = time.perf_counter()
        train(cfg, run, resume=(run / "checkpoints" / "last.zip").exists(), progress=False)
        result = json.loads((run / "config.json").read_text())["result"]
        entry = {"wall_clock_s": round(time.perf_counter() - started, 1), **result}
        # read again just before writing: another seeds command may share the folder (other configurations)
        log = json.loads(log_path.read_text()) if log_path.exists() else {}
        write_json_atomic(log_path, {**log, name: entry})
        info(f"[seeds] {name}: {entry}")
    if c.ship_to is not None:
        ship_runs(c, c.ship_to)
    return 0


def ship_runs(c: SeedsConfig, trackers: Path) -> list[Path]:
    """Copy each finished run of ``c`` to ``trackers/<run name>``; returns the copies."""
    check_writable(trackers)
    copies = []
    for seed, action_type, reward in itertools.product(c.seeds, c.action_types, c.rewards):
        run = c.out / run_name(action_type, reward, seed)
        if not (run / "model.zip").exists():
            info(f"[seeds] {run} has not finished training; not shipped")
            continue
        dst = trackers / run.name
        with removed_if_unused(dst):
            copy_run(run, dst)
        copies.append(dst)
    info(f"[seeds] shipped {len(copies)} runs to {trackers}")
    return copies


if __name__ == "__main__":
    sys.exit(main())

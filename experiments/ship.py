"""Promote a training run to a shipped tracker: ``python -m experiments.ship RUN NAME``.

Copies the run's ``model.zip`` (with the Adam moments dropped, which only training needs),
``config.json``, ``episodes.csv`` and ``learning_curve.png`` to ``trackers/NAME/`` of the
home (:mod:`pz_activetrack.tools.home`: the checkout, or ``PZ_ACTIVETRACK_HOME``), evaluates the
model there on ``--episodes`` fixed-seed episodes of its training setup
(:func:`eval.runner.evaluate_run`) into ``trackers/NAME/eval.json``, and rewrites the
table ``trackers/README.md`` from every shipped tracker's ``eval.json``. A shipping that
fails (an unreadable model, no Vulkan device for the evaluation) leaves no
``trackers/NAME``. A torch export (``python -m train.rllib``'s ``export/RUN_tracker``)
ships as its ``policy.pt`` and ``config.json``.
"""

from __future__ import annotations

import json
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

import tyro

from eval.runner import evaluate_run
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.policies.export_files import TORCH_EXPORT_FILE, is_torch_export
from pz_activetrack.policies.torch_policy import load_network
from pz_activetrack.tools import home
from pz_activetrack.tools.atomic import write_json_atomic, write_text_atomic
from pz_activetrack.tools.cli import OutputOptions, check_writable, info, parse, removed_if_unused, run_main
from pz_activetrack.tools.runs import load_model, model_path, save_model_atomic
from train.ppo import TrackerPPO

PROG = "python -m experiments.ship"
SHIPPED_FILES = ("config.json", "episodes.csv", "learning_curve.png")


def copy_without_optimizer(src: Path, dst: Path) -> None:
    """Save the model of ``src`` to ``dst`` with an empty optimizer state (the Adam
    moments are two thirds of the file); it loads and acts the same, and a training
    resumed from it starts with fresh moments."""
    save_without_optimizer(load_model(TrackerPPO, src, device="cpu"), dst)


def save_without_optimizer(model: TrackerPPO, dst: Path) -> None:
    model.policy.optimizer.state.clear()
    save_model_atomic(model, dst)


def table(trackers: Path | None = None) -> str:
    trackers = trackers or home.trackers_dir()
    rows = ["| tracker | action | reward | gamma | training steps | steps / episode (95% CI) | "
            "distance error m (95% CI) | lost rate |", "|---|---|---|---|---|---|---|---|"]
    for folder in sorted(trackers.glob("*/eval.json")):
        e = json.loads(folder.read_text())
        c = json.loads((folder.parent / "config.json").read_text())
        t = c["train"]
        steps = c.get("result", {}).get("timesteps", c.get("env_steps", "?"))  # an export: the trainer's count
        rows.append(
            f"| {folder.parent.name} | {t['action_type']} | {t['reward']} | {t['gamma']} | "
            f"{int(steps) if isinstance(steps, float) else steps} | {e['steps_per_episode']:.0f} ± "
            f"{e['steps_per_episode_ci95']:.0f} | {e['distance_error_m']:.3f} ± {e['distance_error_m_ci95']:.3f} | "
            f"{e['lost_rate']:.2f} |")
    return "\n".join(rows) + "\n"


def write_table(trackers: Path | None = None) -> str:
    """Rewrite ``trackers/README.md`` (its ``HEADER.md`` + the table); returns the table."""
    trackers = trackers or home.writable_home() / "trackers"
    header = (trackers / "HEADER.md").read_text() if (trackers / "HEADER.md").exists() else ""
    text = table(trackers)
    write_text_atomic(trackers / "README.md", header + text)
    return text


def copy_run(run: Path, dst: Path, model: TrackerPPO | None = None) -> None:
    """Store ``run`` in ``dst`` as a shipped tracker: its model (``model`` if already
    loaded) without the optimizer state, and its ``SHIPPED_FILES``."""
    save_without_optimizer(model or load_model(TrackerPPO, model_path(run), device="cpu"), dst / "model.zip")
    for filename in SHIPPED_FILES:
        if (run / filename).exists():
            shutil.copyfile(run / filename, dst / filename)


def copy_export(export: Path, dst: Path) -> None:
    """Store a torch export (``python -m train.rllib``'s ``export/RUN_tracker``) in ``dst``."""
    dst.mkdir(parents=True, exist_ok=True)
    for filename in (TORCH_EXPORT_FILE, "config.json"):
        shutil.copyfile(export / filename, dst / filename)


def ship_run(run: Path, name: str, episodes: int = 100, trackers: Path | None = None) -> Path:
    """Copy ``run`` (a python -m train run, or a torch export) to ``trackers/NAME``, evaluate it
    there, rewrite the table; returns the folder."""
    trackers = trackers or home.writable_home() / "trackers"
    export = is_torch_export(run)
    # an unreadable run fails before any copy
    model = None if export else load_model(TrackerPPO, model_path(run), device="cpu")
    if export:
        load_network(run)
    dst = trackers / name
    with removed_if_unused(dst):
        if export:
            copy_export(Path(run), dst)
        else:
            copy_run(run, dst, model)
        write_json_atomic(dst / "eval.json", evaluate_run(dst, episodes))
    write_table(trackers)
    return dst


@dataclass(frozen=True)
class ShipCommand(OutputOptions):
    """Promote a training run to a shipped tracker (copy, evaluate, rewrite trackers/README.md)."""

    run: tyro.conf.Positional[Path | None] = None
    """run folder written by python -m train, or a torch export (python -m train.rllib's export/RUN_tracker)"""
    name: tyro.conf.Positional[str | None] = None
    """name under trackers/"""
    episodes: int = 100
    """evaluation episodes on the run's training setup"""
    table_only: bool = False
    """only rewrite trackers/README.md"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.table_only and (self.run is None or self.name is None):
            raise ConfigError("RUN and NAME are required (or --table-only)")
        if self.name is not None and (not self.name or Path(self.name).name != self.name or self.name[0] == "."):
            raise ConfigError(f"NAME must be a plain folder name under trackers/, got {self.name!r}")


def main(argv: list[str] | None = None) -> int:
    def body(args: list[str]) -> int:
        command = parse(ShipCommand, args, PROG)
        trackers = home.writable_home() / "trackers"
        check_writable(trackers, flag=home.HOME_ENV)
        if not command.table_only:
            ship_run(command.run, command.name, command.episodes, trackers)
        info(write_table(trackers))
        return 0

    return run_main(PROG, body, argv)


if __name__ == "__main__":
    sys.exit(main())

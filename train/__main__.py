"""``python -m train``: train a tracker (see ``--help``)."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import tyro

from pz_activetrack.exceptions import RunNotFoundError
from pz_activetrack.policies.targets import make_target
from pz_activetrack.tools.cli import OutputOptions, check_writable, info, parse, removed_if_unused, run_main

from .config import TrainConfig
from .run import train

PROG = "python -m train"


@dataclass(frozen=True)
class TrainCommand(OutputOptions):
    """Train a tracker with PPO (Stable-Baselines3 through SuperSuit) on a pz-activetrack setup.
    Defaults are the paper's Table I."""

    config: TrainConfig = field(default_factory=TrainConfig)
    out: Path | None = None
    """output folder (default runs/<setup>_<action type>_<reward>)"""
    resume: bool = False
    """continue the run in --out from its last checkpoint with its saved configuration; only --episodes /
    --timesteps may change, to extend the budget"""

    def output(self) -> Path:
        c = self.config
        return self.out or Path("runs") / f"{c.setup}_{c.action_type}_{c.reward}"

    def budget(self) -> dict:
        """The budget fields given on the command line (they extend a resumed run)."""
        defaults = TrainConfig()
        return {name: getattr(self.config, name) for name in ("episodes", "timesteps")
                if getattr(self.config, name) != getattr(defaults, name)}

    def check(self) -> None:
        """What can be checked before a folder is made: the output location, the target and
        the weights to start from (a resumed run checks its own folder)."""
        check_writable(self.output())
        if self.resume:
            return
        make_target(self.config.target)  # an unknown or unreadable target fails here
        if self.config.init_from and not Path(self.config.init_from).is_file():
            raise RunNotFoundError(f"--init-from {self.config.init_from}: no such model.zip")


def main(argv: list[str] | None = None) -> int:
    def body(args: list[str]) -> int:
        command = parse(tyro.conf.OmitArgPrefixes[TrainCommand], args, PROG)
        command.check()
        out = command.output()
        # a run that fails before its first episode (no Vulkan device, a corrupt --init-from) leaves no folder
        with removed_if_unused(out, used=lambda: (out / "episodes.csv").exists()):
            model = train(command.config, out, resume=command.resume, budget=command.budget())
        info(f"model: {model}")
        return 0

    return run_main(PROG, body, argv)


if __name__ == "__main__":
    sys.exit(main())

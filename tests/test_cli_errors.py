"""User errors through the real command lines: one line on stderr, exit status 2, nothing
written; an unexpected error keeps its traceback (status 1); ``--debug`` shows the
traceback of a user error too.

Each command runs in a subprocess, in an empty folder (``tmp_path``) that holds only the
files a case needs (a truncated checkpoint, a file standing where a folder should be), with
the home (``PZ_ACTIVETRACK_HOME``) pointed at a copy of the shipped trackers' folder
layout, so that a command that writes anything, there or in the current folder, is seen.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pz_activetrack.rendering.renderer import RENDER_DEVICE_ENV
from pz_activetrack.tools.home import HOME_ENV

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "trackers" / "setup1_discrete_td"
NO_VULKAN = {RENDER_DEVICE_ENV: "nonsense"}
PROC = "/proc/pz-activetrack-test/out"  # a file system nobody can create folders in, root included

# (command and arguments, text the one line must contain, extra environment)
CASES = {
    "train: --gamma 2": (["train", "--gamma", "2"], "gamma must be in [0, 1], got 2.0", {}),
    "train: unknown setup": (["train", "--setup", "setup9"], "invalid choice 'setup9' for argument '--setup'", {}),
    "train: --resume with nothing to resume": (["train", "--resume", "--out", "runs/none"], "nothing to resume", {}),
    "train: out under a file": (["train", "--out", "a_file/run"], "a_file is not a folder", {}),
    "train: unknown target module": (["train", "--target", "no_such_module:Policy"], "cannot import Policy", {}),
    "train: no Vulkan device": (["train", "--timesteps", "64", "--out", "runs/x"], "no Vulkan rendering device",
                                NO_VULKAN),
    "eval run: truncated model.zip": (["eval", "run", "--tracker", "corrupt", "--out", "res"],
                                      "is not a readable", {}),
    "eval run: unknown target module": (["eval", "run", "--tracker", "random", "--target", "no_such_module:Policy",
                                         "--out", "res"], "cannot import Policy", {}),
    "eval run: missing run folder": (["eval", "run", "--tracker", "runs/missing"], "neither a baseline", {}),
    "eval run: read-only out": (["eval", "run", "--tracker", "random", "--out", PROC], "cannot write to", {}),
    "eval run: no Vulkan device, 2 workers": (["eval", "run", "--tracker", "random", "--episodes", "2",
                                               "--max-cycles", "5", "--processes", "2", "--out", "res"],
                                              "no Vulkan rendering device", NO_VULKAN),
    "eval demo: no shipped trackers": (["eval", "demo", "--trackers", "no_trackers", "--out", "dm"],
                                       "lacks the shipped trackers", {}),
    "eval matrix: corrupt --reuse": (["eval", "matrix", "--trackers", "random", "--reuse", "a_file.json"],
                                     "is not valid JSON", {}),
    "eval tables: unknown table": (["eval", "tables", "--tables", "IX"], "invalid choice 'IX'", {}),
    "eval ladder: missing tracker": (["eval", "ladder", "--trackers", "runs/missing", "--out", "lad"],
                                     "neither a baseline", {}),
    "eval ladder: missing --reuse": (["eval", "ladder", "--reuse", "no_such/matrix.json", "--out", "lad"],
                                     "no_such/matrix.json: no such file (a tables.json or matrix.json)", {}),
    "eval teams: not a team setup": (["eval", "teams", "--setups", "setup1"], "invalid choice 'setup1'", {}),
    "eval record: --format lerobot without LeRobot": (["eval", "record", "--tracker", "privileged", "--setup",
                                                      "crowd_train", "--format", "lerobot", "--out", "ds"],
                                                     "scripts/compat.sh lerobot", {}),
    "seeds: out under a file": (["experiments.seeds", "--out", "a_file/seeds"], "a_file is not a folder", {}),
    "ship: missing run folder": (["experiments.ship", "runs/missing", "new_tracker"], "is not a folder or model.zip",
                                 {}),
    "ship: truncated model.zip": (["experiments.ship", "corrupt", "new_tracker"], "is not a readable", {}),
    "adversary: missing tracker": (["experiments.adversary", "--tracker", "no_such_tracker", "--out", "runs/adv"],
                                   "is not a folder or model.zip", {}),
    "exploit: missing tracker": (["experiments.exploit", "--tracker", "no_such_tracker", "--out", "runs/ex"],
                                 "is not a folder or model.zip", {}),
    "exploit: --budget 10": (["experiments.exploit", "--budget", "10", "--out", "runs/ex"],
                             "--budget must be >= 1000", {}),
    "sweep: --gammas 2": (["experiments.sweep", "--gammas", "2", "--out", "runs/sweep"], "gamma must be in [0, 1]",
                          {}),
    "compare_protocols: unknown reward": (["experiments.compare_protocols", "--rewards", "nope"],
                                          "invalid choice 'nope'", {}),
    "bench: unknown part": (["benchmarks.bench", "--parts", "nope"], "unknown parts ['nope']", {}),
    "bench: out under a file": (["benchmarks.bench", "--parts", "minimal", "--out", "a_file/bench.json"],
                                "a_file is not a folder", {}),
    "memory: unknown setup": (["benchmarks.memory", "--setup", "nope"], "invalid choice 'nope'", {}),
    "privileged_reference: out is a folder": (["benchmarks.privileged_reference", "--out", "a_folder"],
                                              "it is a folder", {}),
    "demo: no Vulkan device": (["pz_activetrack.tools.demo", "--max-cycles", "5", "--out", "dm"],
                               "no Vulkan rendering device", NO_VULKAN),
    "device_check: unknown flag": (["pz_activetrack.tools.device_check", "--nope"], "unrecognized arguments", {}),
    "device_check: no Vulkan device": (["pz_activetrack.tools.device_check"], "no Vulkan rendering device", NO_VULKAN),
}


def _folder(tmp_path: Path) -> tuple[Path, Path, dict]:
    """The empty working folder with the cases' files, the home, and the environment."""
    work, home = tmp_path / "work", tmp_path / "home"
    (home / "trackers").mkdir(parents=True)
    (home / "targets").mkdir()
    work.mkdir()
    (work / "corrupt").mkdir()
    shutil.copyfile(SHIPPED / "config.json", work / "corrupt" / "config.json")
    (work / "corrupt" / "model.zip").write_bytes((SHIPPED / "model.zip").read_bytes()[:100_000])
    (work / "a_file").write_text("")
    (work / "a_file.json").write_text("{not json")
    (work / "a_folder").mkdir()
    env = {**os.environ, "PYTHONPATH": str(ROOT), HOME_ENV: str(home)}
    env.pop(RENDER_DEVICE_ENV, None)
    return work, home, env


def _tree(folder: Path) -> dict[str, bytes | None]:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None) for p in folder.rglob("*")}


def _run(argv: list[str], work: Path, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *argv], cwd=work, env=env, capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("case", list(CASES))
def test_user_error_is_one_line_status_2_and_writes_nothing(case, tmp_path):
    argv, message, extra = CASES[case]
    work, home, env = _folder(tmp_path)
    before = _tree(tmp_path)
    done = _run(argv, work, {**env, **extra})
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1 and ": error: " in lines[0] and message in lines[0], done.stderr
    assert _tree(tmp_path) == before  # nothing created, changed or left behind, in the folder or the home


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_read_only_out_folder(tmp_path):
    work, _, env = _folder(tmp_path)
    (work / "locked").mkdir(mode=0o555)
    done = _run(["eval", "run", "--tracker", "random", "--out", "locked/res"], work, env)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not (work / "locked" / "res").exists()


def test_debug_shows_the_traceback_of_a_user_error(tmp_path):
    work, _, env = _folder(tmp_path)
    done = _run(["eval", "run", "--tracker", "runs/missing", "--debug"], work, env)
    assert done.returncode == 2 and "Traceback (most recent call last)" in done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith("python -m eval: error: ")


def test_an_unexpected_error_keeps_its_traceback_and_status_1(tmp_path):
    work, _, env = _folder(tmp_path)
    (work / "boom.py").write_text("class Boom:\n    def __init__(self):\n        raise RuntimeError('a bug')\n")
    done = _run(["eval", "run", "--tracker", "random", "--target", "boom:Boom"], work, env)
    assert done.returncode == 1 and "Traceback (most recent call last)" in done.stderr
    assert "RuntimeError: a bug" in done.stderr

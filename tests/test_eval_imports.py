"""Evaluating a baseline needs no training stack: ``python -m eval run --tracker privileged``
imports none of torch, Stable-Baselines3 and SuperSuit (the ``train`` extra). The env is
built by the library (``pz_activetrack.envs.setups.make_tracker_parallel_env``), not by
``train``, and learned trackers and targets import torch only when one is loaded.

Each check runs in a fresh interpreter, which reports the modules it imported."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TRAINING_STACK = ("torch", "stable_baselines3", "supersuit")
RUN = ["run", "--tracker", "privileged", "--setup", "setup1", "--episodes", "1", "--max-cycles", "20", "--quiet"]
REPORT = "imported: "


def _imported(code: str) -> tuple[list[str], str]:
    """Run ``code`` in a fresh interpreter; which modules of the training stack it imported, and its stdout."""
    probe = (f"import json, sys\n{code}\n"
             f"print({REPORT!r} + json.dumps(sorted(m for m in {TRAINING_STACK!r} if m in sys.modules)))\n")
    done = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    line = next(line for line in reversed(done.stdout.splitlines()) if line.startswith(REPORT))
    return json.loads(line.removeprefix(REPORT)), done.stdout


@pytest.mark.fast
def test_the_eval_command_line_imports_no_training_stack():
    imported, _ = _imported("import eval.__main__, eval.runner, eval.tables, eval.matrix, eval.teams, eval.video")
    assert imported == []


def test_evaluating_a_baseline_imports_no_training_stack():
    imported, out = _imported(f"from eval.__main__ import main\nstatus = main({RUN!r})\nassert status == 0, status")
    result = json.loads(out[: out.index(REPORT)])  # the result summary that `eval run` prints
    assert (result["tracker"], result["setup"], result["episodes"], result["steps_per_episode"]) == (
        "privileged", "setup1", 1, 20.0)
    assert imported == [], f"python -m eval {' '.join(RUN)} imported {imported}"


def test_a_learned_tracker_still_loads_torch_on_demand():
    code = ("from eval.runner import make_tracker\nfrom pz_activetrack.envs.setups import make_tracker_parallel_env\n"
            "env = make_tracker_parallel_env('setup1', {'action_type': 'discrete'})\n"
            "policy = make_tracker('trackers/setup1_discrete_td', env)\nenv.close()")
    imported, _ = _imported(code)
    assert "torch" in imported and "stable_baselines3" in imported

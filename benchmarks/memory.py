"""Resident memory over many resets and steps: ``python -m benchmarks.memory``.

Runs ``--resets`` resets (each followed by one step) and then ``--steps`` steps (random
actions, resets at episode ends) of the default env, in the obstacle setup's world by
default so that every reset also builds a new scene for a new obstacle layout, and samples the process's RSS
(``/proc/self/statm``). Growth is measured from the sample after ``--warmup`` resets
(shader compilation and allocator pools settle first) to the end. Writes
``benchmarks/results/memory.json``; the goal is growth < 50 MB.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import pz_activetrack
from pz_activetrack.envs import setups
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.tools.atomic import write_json_atomic
from pz_activetrack.tools.cli import OutputOptions, check_writable_file, info, parse, progress_bar, run_main
from train.config import SetupName

PROG = "python -m benchmarks.memory"


def rss_mb() -> float:
    with open("/proc/self/statm") as handle:
        return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


@dataclass(frozen=True)
class MemoryCommand(OutputOptions):
    """Resident memory over many resets and steps (see the module docstring of benchmarks.memory)."""

    resets: int = 10_000
    """resets, each followed by one step"""
    steps: int = 100_000
    """steps after the resets (random actions, resets at episode ends)"""
    warmup: int = 200
    """resets before the baseline sample"""
    setup: SetupName = "obstacles"
    """the setup whose world is reset (obstacles: every reset also builds a new scene for a new layout)"""
    out: Path = Path("benchmarks/results/memory.json")
    """the JSON file written"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.resets < 1 or self.steps < 0 or self.warmup < 0:
            raise ConfigError("--resets must be >= 1, --steps and --warmup >= 0")


def main(argv: list[str] | None = None) -> int:
    return run_main(PROG, lambda args: measure(parse(MemoryCommand, args, PROG)), argv)


def measure(args: MemoryCommand) -> int:
    check_writable_file(args.out)
    env = pz_activetrack.parallel_env(**setups.env_kwargs(args.setup))
    rng = np.random.default_rng(0)
    n = env.action_space("tracker_0").n
    samples, start = [], time.perf_counter()

    def act():
        return {"tracker_0": int(rng.integers(n)), "target_0": rng.uniform(-0.5, 0.5, 2).astype(np.float32)}

    baseline = None
    for i in progress_bar(range(args.resets), desc="resets", unit="reset"):
        env.reset(seed=i)
        env.step(act())
        if i + 1 == args.warmup:
            baseline = rss_mb()
        if i % 500 == 0:
            samples.append({"phase": "resets", "i": i, "rss_mb": rss_mb()})
    if baseline is None:
        baseline = rss_mb()
    env.reset(seed=0)
    for i in progress_bar(range(args.steps), desc="steps", unit="step"):
        if not env.agents:
            env.reset()
        env.step(act())
        if i % 5000 == 0:
            samples.append({"phase": "steps", "i": i, "rss_mb": rss_mb()})
    end = rss_mb()
    env.close()
    result = {"setup": args.setup, "resets": args.resets, "steps": args.steps, "warmup_resets": args.warmup,
              "baseline_rss_mb": round(baseline, 1), "final_rss_mb": round(end, 1),
              "growth_mb": round(end - baseline, 1), "peak_sampled_rss_mb": round(max(s["rss_mb"] for s in samples), 1),
              "wall_clock_s": round(time.perf_counter() - start, 1), "samples": samples}
    write_json_atomic(args.out, result)
    info({k: v for k, v in result.items() if k != "samples"})
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Where one env process spends its CPU, thread by thread: ``python -m benchmarks.threads``.

Steps the tracker-only env of ``--setup`` (random tracker actions, resets at episode ends)
for ``--steps`` steps after ``--warmup`` and reads every thread's user + system CPU time
from ``/proc/self/task/*/stat`` before and after. Prints, and writes as JSON, the wall
time per step and each thread's CPU time per step: the Python thread that steps the env,
and the threads the libraries started (lavapipe's Vulkan submit thread, which executes
the camera's command buffers, Mesa's shader-cache thread, OpenBLAS's idle workers).
A thread busy for less than the wall time waits for another one: the difference between
the wall time and the busiest thread's CPU time is hand-off latency on the critical path.
``PZ_ACTIVETRACK_RENDER_AFFINITY`` applies as in any env process (``pin``: every thread on
one core); the JSON records it.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from pz_activetrack import setups
from pz_activetrack.affinity import thread_ids
from pz_activetrack.atomic import write_json_atomic
from pz_activetrack.cli import OutputOptions, check_writable_file, info, parse, run_main
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.rendering import RENDER_AFFINITY_ENV
from train.config import SetupName

PROG = "python -m benchmarks.threads"
_CLOCK_TICKS_PER_S = os.sysconf("SC_CLK_TCK")


def thread_cpu_s() -> dict[int, tuple[str, float]]:
    """Every thread of this process: ``{thread id: (name, user + system CPU seconds)}``."""
    out = {}
    for tid in sorted(thread_ids()):
        try:
            with open(f"/proc/self/task/{tid}/comm") as handle:
                name = handle.read().strip()
            with open(f"/proc/self/task/{tid}/stat") as handle:
                fields = handle.read().rsplit(")", 1)[1].split()
        except FileNotFoundError:  # the thread ended between the listing and the read
            continue
        out[int(tid)] = (name, (int(fields[11]) + int(fields[12])) / _CLOCK_TICKS_PER_S)
    return out


@dataclass(frozen=True)
class ThreadsCommand(OutputOptions):
    """CPU time per env step of each thread of one env process (see the module docstring of
    benchmarks.threads)."""

    setup: SetupName = "setup1"
    """the setup whose tracker-only env is stepped"""
    steps: int = 5000
    """timed env steps (the CPU clock counts in 10 ms ticks: a few thousand steps are needed)"""
    warmup: int = 300
    """env steps before the timing (shaders compile, caches fill)"""
    out: Path = Path("benchmarks/results/threads.json")
    """the JSON file written"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.steps < 1 or self.warmup < 0:
            raise ConfigError("--steps must be >= 1 and --warmup >= 0")


def main(argv: list[str] | None = None) -> int:
    return run_main(PROG, lambda args: measure(parse(ThreadsCommand, args, PROG)), argv)


def measure(args: ThreadsCommand) -> int:
    check_writable_file(args.out)
    env = setups.make_env(args.setup)
    space = env.action_space(env.possible_agents[0])
    space.seed(0)
    env.reset(seed=0)

    def run(steps: int) -> None:
        for _ in range(steps):
            if not env.agents:
                env.reset()
            env.step({agent: space.sample() for agent in env.agents})

    run(args.warmup)
    before, start = thread_cpu_s(), time.perf_counter()
    run(args.steps)
    wall_s, after = time.perf_counter() - start, thread_cpu_s()
    env.close()
    main_thread = threading.get_native_id()
    threads = []
    for tid, (name, cpu) in sorted(after.items()):
        used = cpu - before.get(tid, (name, 0.0))[1]
        threads.append({"thread": "the stepping (Python) thread" if tid == main_thread else name,
                        "cpu_ms_per_step": round(1e3 * used / args.steps, 3)})
    result = {"setup": args.setup, "steps": args.steps, "wall_ms_per_step": round(1e3 * wall_s / args.steps, 3),
              "env_steps_per_s": round(args.steps / wall_s, 1),
              "cpu_ms_per_step_all_threads": round(sum(t["cpu_ms_per_step"] for t in threads), 3),
              "threads": sorted(threads, key=lambda t: -t["cpu_ms_per_step"]),
              "render_affinity": os.environ.get(RENDER_AFFINITY_ENV, "free"),
              "date": time.strftime("%Y-%m-%d")}
    write_json_atomic(args.out, result)
    info(result)
    return 0


if __name__ == "__main__":
    sys.exit(main())

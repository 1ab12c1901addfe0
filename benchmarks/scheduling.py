"""A vector env's workers under ``SCHED_BATCH`` or not, interleaved: ``python -m benchmarks.scheduling``.

One :func:`pz_activetrack.make_vector_env` (``--num-envs`` envs of setup 1 in the default
workers, random discrete actions, synchronous steps) whose workers' scheduling policy is
switched between Linux's default ``SCHED_OTHER`` and ``SCHED_BATCH``
(:func:`pz_activetrack.affinity.batch_scheduling`) every ``--block`` steps, ``--blocks``
times, so that both policies see the same machine, envs and episodes' mix, and the
machine's drift falls on both alike. Prints, and writes as JSON, each policy's env steps/s
over its blocks and the parent's time per step in ``step_async`` (writing every worker its
actions, which wakes it: under ``SCHED_OTHER`` a worker pinned to the parent's core can
take the core from the parent there, before the next worker has its actions).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pz_activetrack.affinity import batch_scheduling
from pz_activetrack.atomic import write_json_atomic
from pz_activetrack.cli import OutputOptions, check_writable_file, info, parse, run_main
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.vector_env import VectorEnvOptions, make_vector_env

PROG = "python -m benchmarks.scheduling"
POLICIES = ("other", "batch")


@dataclass(frozen=True)
class SchedulingCommand(OutputOptions):
    """Env steps/s of one vector env with its workers under SCHED_OTHER and SCHED_BATCH in
    alternating blocks (see the module docstring of benchmarks.scheduling)."""

    num_envs: int = 8
    """envs of the vector env (workers: the default, one per core)"""
    block: int = 150
    """timed vector steps per block, after 20 untimed ones under the block's policy"""
    blocks: int = 40
    """blocks in all, alternating the policies"""
    out: Path = Path("benchmarks/results/scheduling.json")
    """the JSON file written"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.num_envs < 1 or self.block < 1 or self.blocks < 2:
            raise ConfigError("--num-envs and --block must be >= 1 and --blocks >= 2")


def main(argv: list[str] | None = None) -> int:
    return run_main(PROG, lambda args: measure(parse(SchedulingCommand, args, PROG)), argv)


def measure(args: SchedulingCommand) -> int:
    check_writable_file(args.out)
    if not hasattr(os, "SCHED_BATCH"):
        raise ConfigError("SCHED_BATCH is a Linux scheduling policy; this system has none")
    envs = make_vector_env("setup1", args.num_envs, options=VectorEnvOptions(batch_scheduling=False))
    rng = np.random.default_rng(0)
    n_actions = int(envs.single_action_space.n)
    spent = {policy: {"wall_s": 0.0, "send_s": 0.0, "steps": 0} for policy in POLICIES}
    try:
        envs.reset(seed=0)
        for _ in range(200):
            envs.step(rng.integers(n_actions, size=args.num_envs))
        for block in range(args.blocks):
            policy = POLICIES[block % 2]
            for pid in envs.worker_pids:
                if not batch_scheduling(pid, batch=policy == "batch"):  # else both rows would be one policy
                    raise ConfigError(f"could not set the scheduling policy of worker {pid} (its threads are "
                                      "not listed in /proc, or the system refuses)")
            for _ in range(20):
                envs.step(rng.integers(n_actions, size=args.num_envs))
            start = time.perf_counter()
            for _ in range(args.block):
                actions = rng.integers(n_actions, size=args.num_envs)
                sending = time.perf_counter()
                envs.step_async(actions)
                spent[policy]["send_s"] += time.perf_counter() - sending
                envs.step_wait()
            spent[policy]["wall_s"] += time.perf_counter() - start
            spent[policy]["steps"] += args.block
    finally:
        envs.close()
    rates = {policy: round(d["steps"] * args.num_envs / d["wall_s"], 1) for policy, d in spent.items()}
    sending_ms = {policy: round(1e3 * d["send_s"] / d["steps"], 3) for policy, d in spent.items()}
    result = {"num_envs": args.num_envs, "num_workers": len(envs.worker_pids), "block": args.block,
              "blocks": args.blocks, "env_steps_per_s": rates,
              "step_async_ms_per_step": sending_ms,
              "batch_over_other": round(rates["batch"] / rates["other"], 3), "date": time.strftime("%Y-%m-%d")}
    write_json_atomic(args.out, result)
    info(result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

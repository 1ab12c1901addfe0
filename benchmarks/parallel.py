"""Whole-machine throughput parts of ``python -m benchmarks.bench``: the reference of N
independent env processes, and the Gymnasium vector env of worker processes.

* ``independent-N``: N processes, each one tracker-only env (``setups.make_env("setup1")``,
  random discrete actions, resets at episode ends) stepping alone, all at the same time
  for the same wall-clock window after a barrier: their total steps/s is what the machine
  gives to env processes that share nothing, the figure a vector env is held against;
* ``vector-ExW``: :func:`pz_activetrack.make_vector_env` with E envs in W workers, pinned
  (``-nopin``: left to the scheduler) and under ``SCHED_BATCH`` (``-nobatch``: the default
  policy), stepped synchronously with random actions;
* ``vector-async-ExW``: the same with ``batch_size`` = one worker's envs, stepped with
  ``send``/``recv`` (EnvPool style: each worker steps again as soon as it is done);
* ``arenas-ExW`` / ``lockstep-ExW``: W processes, each pinned to a core with E/W arenas of
  :class:`pz_activetrack.vector.arenas.ArenaBatch` (what a vector env's worker holds),
  stepping on their own, or in lock-step through a barrier after every step with no
  parent in the loop: the cost of synchronous stepping itself, below any vector env's.

Every part counts env steps over the same window (``--window`` seconds) after a warm-up.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time

import numpy as np

from pz_activetrack.envs import setups
from pz_activetrack.rendering.affinity import pin_process, usable_cores
from pz_activetrack.rendering.renderer import RENDER_AFFINITY_ENV
from pz_activetrack.vector.arenas import ArenaBatch
from pz_activetrack.vector.vector_env import VectorEnvOptions, make_vector_env


def _action_pool(n: int, size: int = 1024, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(n, size=size)


def _solo(seed: int, warmup: int, window_s: float, barrier, conn) -> None:
    """One independent env process: warm up, wait for the others, step for the window.
    With ``PZ_ACTIVETRACK_RENDER_AFFINITY=pin`` process ``seed`` (its rank) is pinned to core
    ``seed`` first, so that the processes do not pin themselves to one shared core."""
    if os.environ.get(RENDER_AFFINITY_ENV) == "pin":
        cores = usable_cores()
        pin_process(cores[seed % len(cores)])  # before the renderer exists, as a vector env's worker
    env = setups.make_env("setup1")
    pool = _action_pool(env.action_space("tracker_0").n, seed=seed)
    env.reset(seed=seed)

    def step(i: int) -> None:
        if not env.agents:
            env.reset()
        env.step({"tracker_0": int(pool[i % len(pool)])})

    for i in range(warmup):
        step(i)
    barrier.wait()
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < window_s:
        step(steps)
        steps += 1
    conn.send(steps / (time.perf_counter() - start))
    env.close()


def measure_independent(processes: int, warmup: int, window_s: float) -> dict:
    """Total steps/s of ``processes`` independent env processes stepping at once."""
    context = mp.get_context("spawn")  # fresh processes, nothing shared with this one
    return _run_processes(context, processes, _solo, warmup, window_s, context.Barrier(processes))


def _run_processes(context, processes: int, target, *args) -> dict:
    """Run ``target(rank, *args, conn)`` in ``processes`` processes of ``context``; each sends
    its steps/s on ``conn``. Their total and each one's rate."""
    pipes = [context.Pipe(duplex=False) for _ in range(processes)]
    procs = [context.Process(target=target, args=(rank, *args, send)) for rank, (_, send) in enumerate(pipes)]
    for proc in procs:
        proc.start()
    rates = [receive.recv() for receive, _ in pipes]
    for proc in procs:
        proc.join()
    return {"steps_per_s": float(sum(rates)), "per_process_steps_per_s": rates}


def measure_vector(num_envs: int, num_workers: int, warmup: int, window_s: float, pin: bool = True,
                   asynchronous: bool = False, batch_scheduling: bool = True) -> dict:
    """Total env steps/s of ``make_vector_env`` over the window (synchronous steps, or
    send/recv of one worker's envs at a time), and the CPU time of this process (the
    parent, which shares the cores with the workers) per env step."""
    batch = num_envs // num_workers if asynchronous else None
    venv = make_vector_env("setup1", num_envs, num_workers,
                           options=VectorEnvOptions(pin_workers=pin, batch_size=batch,
                                                    batch_scheduling=batch_scheduling))
    pool = _action_pool(venv.single_action_space.n)
    rng = np.random.default_rng(0)
    venv.reset(seed=0)
    ids = np.arange(num_envs)

    def step() -> int:
        nonlocal ids
        actions = pool[rng.integers(len(pool), size=len(ids))]
        if not asynchronous:
            venv.step(actions)
            return num_envs
        venv.send(actions, ids)
        ids = venv.recv()[-1]
        return len(ids)

    done = 0
    while done < warmup:
        done += step()
    steps, start, cpu = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - start < window_s:
        steps += step()
    rate = steps / (time.perf_counter() - start)
    parent_cpu_s = time.process_time() - cpu  # this process's threads: what the parent takes from the workers' cores
    venv.close()
    return {"steps_per_s": rate, "parent_cpu_us_per_env_step": parent_cpu_s / steps * 1e6}


def _arena_process(rank: int, arenas: int, warmup: int, window_s: float, lockstep: bool, barrier, stop, conn) -> None:
    """One process of ``arenas-ExW`` / ``lockstep-ExW``: pinned, warm, then stepping for the
    window; in lock-step every process waits for the others after each step, and rank 0 says
    when the window is over (so all processes stop after the same step)."""
    cores = usable_cores()
    pin_process(cores[rank % len(cores)])  # before the renderer exists, as a vector env's worker
    venv = ArenaBatch("setup1", num_envs=arenas, seed=rank * arenas)
    pool = _action_pool(venv.single_action_space.n, seed=rank)
    venv.reset()

    def step(i: int) -> None:
        venv.step([int(pool[(i * arenas + k) % len(pool)]) for k in range(arenas)])

    for i in range(warmup):
        step(i)
    barrier.wait()
    steps, start = 0, time.perf_counter()
    while True:
        step(steps)
        steps += 1
        over = time.perf_counter() - start >= window_s
        if not lockstep:
            if over:
                break
            continue
        if rank == 0 and over:
            stop.value = 1
        barrier.wait()
        if stop.value:
            break
    conn.send(steps * arenas / (time.perf_counter() - start))
    venv.close()


def measure_arena_processes(num_envs: int, processes: int, warmup: int, window_s: float,
                            lockstep: bool) -> dict:
    """Total env steps/s of ``processes`` arena processes (free or in lock-step)."""
    if num_envs % processes:
        raise ValueError(f"arenas-/lockstep-ExW needs E a multiple of W, got {num_envs}x{processes}")
    context = mp.get_context("spawn")
    return _run_processes(context, processes, _arena_process, num_envs // processes, warmup, window_s, lockstep,
                          context.Barrier(processes), context.Value("i", 0))

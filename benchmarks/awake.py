"""Envs with and without :mod:`pz_activetrack.awake`'s helpers, interleaved: ``python -m benchmarks.awake``.

Two measurements, each alternating the settings in short blocks so that both see the same
machine and its drift falls on both alike:

* **one env process** (this one): for each of ``--setups``, the tracker-only env with
  seeded random actions (resets included), ``--block`` steps at a time, with this
  process's helpers running (:func:`pz_activetrack.awake.start`) or stopped, ``--blocks``
  times;
* **vector env against independent processes**: ``make_vector_env("setup1", --num-envs)``
  built twice, with ``VectorEnvOptions(keep_cores_awake=True)`` and without, and one plain
  env process per core stepping setup 1 on its own (the reference of
  ``python -m benchmarks.bench``'s ``independent-N``); ``--rounds`` rounds of one
  ``--window``-second window each, in rotating order.

With ``--halt-poll-ns N`` (root, on a KVM guest with Linux's ``cpuidle-haltpoll`` driver)
a third setting, ``haltpoll``, runs without helpers while
``/sys/module/haltpoll/parameters/guest_halt_poll_ns`` is N (the machine's own value is
put back after every such block and at the end, also on errors): the kernel's own
polling, against which the helpers are compared. Independent processes always run with
the machine's own value.

Also records the machine's guest halt polling (:func:`pz_activetrack.awake.guest_halt_poll_ns`),
which decides whether there is anything to gain. Prints, and writes as JSON, env steps/s per
setting and their ratios.
"""

from __future__ import annotations

import functools
import multiprocessing as mp
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pz_activetrack import awake, setups
from pz_activetrack.affinity import usable_cores
from pz_activetrack.atomic import write_json_atomic
from pz_activetrack.cli import OutputOptions, check_writable_file, info, parse, run_main
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.vector_env import VectorEnvOptions, make_vector_env
from pz_activetrack.world import TRACKER

PROG = "python -m benchmarks.awake"
SETTINGS = ("plain", "awake")
MARK_EVERY = 50  # an independent process notes the time every this many steps


@dataclass(frozen=True)
class AwakeCommand(OutputOptions):
    """Env steps/s with and without the helpers that keep cores awake, interleaved (see the
    module docstring of benchmarks.awake)."""

    setups: tuple[str, ...] = ("setup1", "setup2", "crowd_test")
    """setups stepped in this process (none: skip that measurement)"""
    block: int = 300
    """timed env steps per block in this process, after 30 untimed ones"""
    blocks: int = 16
    """blocks per setup and pair of settings: each setting runs blocks / 2 blocks, in rotating order"""
    num_envs: int = 8
    """envs of the vector env (0: skip the vector measurement)"""
    window: float = 4.0
    """seconds each of independent / vector plain / vector awake steps per round"""
    rounds: int = 6
    """rounds of the vector measurement"""
    halt_poll_ns: int | None = None
    """also measure with the kernel's guest halt polling set to this many ns (needs root)"""
    out: Path = Path("benchmarks/results/awake/awake.json")
    """the JSON file written"""

    def __post_init__(self) -> None:
        super().__post_init__()
        unknown = [s for s in self.setups if s not in setups.SETUPS]
        if unknown:
            raise ConfigError(f"unknown setup(s) {unknown}; choose from {sorted(setups.SETUPS)}")
        if self.block < 1 or self.blocks < 2 or self.num_envs < 0 or self.window <= 0 or self.rounds < 1:
            raise ConfigError("--block >= 1, --blocks >= 2, --num-envs >= 0, --window > 0 and --rounds >= 1")
        if self.halt_poll_ns is not None and self.halt_poll_ns < 0:
            raise ConfigError(f"--halt-poll-ns must be >= 0, got {self.halt_poll_ns}")

    @property
    def settings(self) -> tuple[str, ...]:
        return SETTINGS if self.halt_poll_ns is None else (*SETTINGS, "haltpoll")


def main(argv: list[str] | None = None) -> int:
    return run_main(PROG, lambda args: measure(parse(AwakeCommand, args, PROG)), argv)


def measure(args: AwakeCommand) -> int:
    check_writable_file(args.out)
    if awake.requested():
        raise ConfigError(f"unset {awake.KEEP_AWAKE_ENV}: this benchmark starts and stops the helpers itself")
    own = awake.guest_halt_poll_ns()
    if args.halt_poll_ns is not None:
        if own is None or not os.access(awake.HALT_POLL_PATH, os.W_OK):
            raise ConfigError(f"--halt-poll-ns needs a writable {awake.HALT_POLL_PATH} (root, on a KVM guest "
                              "with the cpuidle-haltpoll driver); leave it out to compare the helpers alone")
    result = {"guest_halt_poll_ns": own, "halt_poll_ns_tried": args.halt_poll_ns, "cores": len(usable_cores()),
              "date": time.strftime("%Y-%m-%d")}
    try:
        if args.setups:
            result["one_process"] = _one_process(args, own)
        if args.num_envs:
            result["vector"] = _vector(args, own)
    finally:
        _set_machine("plain", args, own)
    write_json_atomic(args.out, result)
    info(result)
    return 0


def _set_machine(setting: str, args: AwakeCommand, own: int | None) -> None:
    """The kernel's guest halt polling for ``setting`` (only with --halt-poll-ns): the value
    tried for "haltpoll", the machine's own (``own``) for every other setting."""
    if args.halt_poll_ns is not None:
        awake.HALT_POLL_PATH.write_text(str(args.halt_poll_ns if setting == "haltpoll" else own))


def _apply(setting: str, args: AwakeCommand, own: int | None) -> None:
    """Put this process and the machine in ``setting`` for the next block."""
    if setting == "awake":
        awake.start(usable_cores())
    else:
        awake.stop()
    _set_machine(setting, args, own)


def _one_process(args: AwakeCommand, own: int | None) -> dict:
    runs = {}
    for name in args.setups:
        env = setups.make_env(name)
        env.reset(seed=0)
        space = env.unwrapped.action_space(TRACKER)
        space.seed(0)
        run = functools.partial(_step_randomly, env, space)
        run(300)  # shaders, caches
        settings = args.settings
        spent = dict.fromkeys(settings, 0.0)
        try:
            for block in range(args.blocks * len(settings) // 2):
                turn = block // len(settings)  # each turn runs every setting once, in rotated order
                setting = settings[(block + turn) % len(settings)]
                _apply(setting, args, own)
                run(30)
                start = time.perf_counter()
                run(args.block)
                spent[setting] += time.perf_counter() - start
        finally:
            _apply("plain", args, own)
            env.close()
        steps = args.block * (args.blocks * len(settings) // 2) / len(settings)
        rates = {s: round(steps / spent[s], 1) for s in settings}
        runs[name] = {"env_steps_per_s": rates,
                      "over_plain": {s: round(rates[s] / rates["plain"], 3) for s in settings if s != "plain"}}
    return runs


def _step_randomly(env, space, steps: int) -> None:
    """``steps`` steps of a tracker-only env with random actions, resetting ended episodes."""
    for _ in range(steps):
        if not env.agents:
            env.reset()
        env.step({TRACKER: space.sample()})


def _independent(rank: int, go, stop, marks_out) -> None:
    """One plain env process of the reference: steps setup 1 while ``go`` is set."""
    env = setups.make_env("setup1")
    env.reset(seed=rank)
    space = env.unwrapped.action_space(TRACKER)
    space.seed(rank)
    marks, n = [], 0
    _step_randomly(env, space, 300)
    marks_out.put(("ready", rank))
    while not stop.is_set():
        if not go.wait(0.05):
            continue
        _step_randomly(env, space, 1)
        n += 1
        if n % MARK_EVERY == 0:
            marks.append((time.perf_counter(), n))
    marks_out.put(("marks", marks))
    env.close()


def _rate(marks: list, start: float, stop: float) -> float:
    inside = [(t, n) for t, n in marks if start <= t <= stop]
    if len(inside) < 2:
        return 0.0
    return (inside[-1][1] - inside[0][1]) / (inside[-1][0] - inside[0][0])


def _vector(args: AwakeCommand, own: int | None) -> dict:
    context = mp.get_context("spawn")
    go, stop, queue = context.Event(), context.Event(), context.Queue()
    cores = len(usable_cores())
    procs = [context.Process(target=_independent, args=(rank, go, stop, queue), daemon=True) for rank in range(cores)]
    for proc in procs:
        proc.start()
    envs = {}
    try:
        for setting in SETTINGS:
            envs[setting] = make_vector_env("setup1", args.num_envs,
                                            options=VectorEnvOptions(keep_cores_awake=setting == "awake"))
        rng = np.random.default_rng(0)
        n_actions = int(envs["plain"].single_action_space.n)
        for vec in envs.values():
            vec.reset(seed=0)
            for _ in range(100):
                vec.step(rng.integers(n_actions, size=args.num_envs))
        for _ in procs:
            queue.get()  # each reference process is warm
        settings = args.settings
        windows, spent = [], {s: [0.0, 0] for s in settings}
        kinds = ("independent", *settings)
        for r in range(args.rounds):
            for kind in kinds[r % len(kinds):] + kinds[:r % len(kinds)]:
                _set_machine(kind, args, own)
                if kind == "independent":
                    go.set()
                    time.sleep(0.3)
                    start = time.perf_counter()
                    time.sleep(args.window)
                    windows.append((start, time.perf_counter()))
                    go.clear()
                    time.sleep(0.1)
                    continue
                vec = envs["plain" if kind == "haltpoll" else kind]
                for _ in range(30):
                    vec.step(rng.integers(n_actions, size=args.num_envs))
                start, steps = time.perf_counter(), 0
                while time.perf_counter() - start < args.window:
                    vec.step(rng.integers(n_actions, size=args.num_envs))
                    steps += args.num_envs
                spent[kind][0] += time.perf_counter() - start
                spent[kind][1] += steps
    finally:
        stop.set()
        go.set()
        for vec in envs.values():
            vec.close()
    all_marks = []
    for _ in procs:
        kind, payload = queue.get(timeout=60)
        if kind == "marks":
            all_marks.append(payload)
    for proc in procs:
        proc.join(10)
    reference = [round(sum(_rate(m, a, b) for m in all_marks), 1) for a, b in windows]
    independent = round(float(np.mean(reference)), 1)
    rates = {s: round(spent[s][1] / spent[s][0], 1) for s in spent}
    return {"num_envs": args.num_envs, "independent_processes": cores, "window_s": args.window,
            "rounds": args.rounds, "independent_env_steps_per_s": independent, "independent_windows": reference,
            "vector_env_steps_per_s": rates,
            "vector_over_independent": {s: round(rates[s] / independent, 3) for s in rates}}


if __name__ == "__main__":
    raise SystemExit(main())

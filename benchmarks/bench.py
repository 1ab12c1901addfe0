"""Throughput benchmark: ``python -m benchmarks.bench`` (``--help``; ``make bench``).

One run reports, side by side (each part in a fresh process, so that SuperSuit can fork
its workers before SAPIEN's renderer exists and peak memory is per part):

* **floor**: a bare SAPIEN loop on the env's own scene (arena, two e-pucks, tracker
  camera): one physics step, ``update_render``, one 64 x 64 picture, colour readback;
* **env**: ``parallel_env().step``, both agents acting (random actions), the camera
  rendered, rewards, infos, the target's IR sensing and resets included; floor and env
  are timed in alternating rounds in the same process and their ratio is the median
  of the per-round ratios (the figure to quote: absolute rates drift on shared
  machines); plus the mean ``reset`` cost;
* **wrapper**: the tracker-only env (scripted target driven by ``PolicyAgentWrapper``);
* **level-SETUP**: the same for any named setup (e.g. ``level-crowd_test`` against
  ``level-setup2``: what the ladder's distractors, randomisation and e-puck models cost;
  ``level-teams_2v2`` ... ``level-teams_4v4``: every tracker acting, one env step each);
* **steered-SETUP**: the tracker-only env of a setup with every tracker steered by the
  privileged PI controller (:class:`pz_activetrack.policies.controllers.PrivilegedTracker`, on the
  true distance and bearing in ``info``; its cost included) instead of random actions: the
  episodes run their full length, as under a tracker that keeps its target (evaluation, a
  trained tracker), so the per-episode reset weighs what it weighs there; random actions
  lose the target within about 60 steps and reset that often;
* **supersuit-1 / supersuit-2**: the training pipeline's SB3 vector env (SuperSuit
  ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``) with 1 env in 1 process and
  2 envs in 2 processes, random actions, total env steps/s;
* **arenas-N**: :class:`pz_activetrack.vector.arenas.ArenaBatch`, N arenas in one process (what
  one vector-env worker steps);
  **arenas-ExW** / **lockstep-ExW**: E arenas in W pinned processes stepping on their own /
  in lock-step with no parent (:mod:`benchmarks.parallel`: what synchronous stepping costs);
* **independent-N** (N = cores by default), **vector-ExW[-nopin][-nobatch]**, **vector-async-ExW**:
  the whole machine: N independent env processes at once (the reference), and
  :func:`pz_activetrack.make_vector_env` with E envs in W worker processes, each over
  the same ``--window`` (:mod:`benchmarks.parallel`); every row gets its ratio to the
  reference measured in the same round;
* **train-1 / train-2 / train-workers-N**: PPO training throughput with
  the paper's settings (updates included) on 1 env in 1 process, 2 SuperSuit envs in 2
  processes and N envs in worker processes (``TrainConfig.vec_backend="workers"``), with
  the time per 1000 env steps spent in
  rollouts and in PPO updates (JSON); **train-bf16-...** the same with bfloat16 CNNs
  (``TrainConfig.cnn_precision="bfloat16"``);
* suffixes run any part with one setting changed: ``-ompactive``: ``OMP_WAIT_POLICY=ACTIVE``
  (torch's threads spin; :mod:`train` sets ``PASSIVE``); ``-follow``:
  ``PZ_ACTIVETRACK_RENDER_AFFINITY=follow`` (the renderer's threads follow the stepping
  thread's core, :func:`pz_activetrack.rendering.renderer.follow_render_threads`); ``-pin``:
  ``PZ_ACTIVETRACK_RENDER_AFFINITY=pin`` (every thread of the part's process on one core,
  :func:`pz_activetrack.rendering.renderer.pin_to_one_core`; ``independent-N-pin``: process ``i`` on
  core ``i``); ``-awake``: ``PZ_ACTIVETRACK_KEEP_CORES_AWAKE=1`` (helper processes keep the
  cores from going idle while the part's envs step, :mod:`pz_activetrack.rendering.awake`; a vector
  env's workers inherit it), ``-noawake``: ``=0`` (none; the default);

and each part's peak resident memory (MB, its process and its workers). ``--repeat R``
runs the list R times, interleaved (absolute rates drift on shared machines: compare
ratios within a round), and reports medians. Prints a Markdown table and writes it with
the raw numbers as JSON (``--out``).
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import re
import resource
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import pz_activetrack
from pz_activetrack.config import EnvConfig
from pz_activetrack.envs import setups
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.policies.controllers import PrivilegedTracker
from pz_activetrack.rendering.awake import KEEP_AWAKE_ENV, guest_halt_poll_ns
from pz_activetrack.rendering.renderer import RENDER_AFFINITY_ENV, device_name, get_renderer
from pz_activetrack.sim.world import TrackingWorld
from pz_activetrack.tools.atomic import write_json_atomic
from pz_activetrack.tools.cli import OutputOptions, check_writable_file, info, parse, progress_bar, run_main
from pz_activetrack.vector.arenas import ArenaBatch
from train.config import TrainConfig
from train.envs import make_vec_env
from train.run import build_model, seed_everything

from .parallel import measure_arena_processes, measure_independent, measure_vector


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


REFERENCE = f"independent-{_cores()}"
PARTS = ("minimal", "default", "wrapper", "supersuit-1", "supersuit-2", "arenas-1", "arenas-2", "arenas-4", "arenas-8",
         REFERENCE, "vector-8x2", "vector-8x2-nopin", "vector-8x4", "vector-async-8x2",
         "train-1", "train-2", "train-workers-4", "train-bf16-1", "train-bf16-workers-4")
# Parts named by a pattern (any numbers): the fixed names above, or these.
PART_PATTERNS = (r"(level|steered)-(" + "|".join(setups.SETUPS) + ")", r"supersuit-\d+", r"arenas-\d+",
                 r"independent-\d+", r"vector-(async-)?\d+x\d+(-nopin)?(-nobatch)?", r"(arenas|lockstep)-\d+x\d+",
                 r"train(-bf16)?(-workers)?-\d+")
# Suffixes that run any part with one environment variable changed (in its fresh process).
SUFFIX_ENV = {
    "-ompactive": ("OMP_WAIT_POLICY", "ACTIVE"),  # torch's threads spin (train sets PASSIVE)
    "-follow": (RENDER_AFFINITY_ENV, "follow"),  # the renderer's threads follow (rendering/renderer.py)
    "-pin": (RENDER_AFFINITY_ENV, "pin"),  # the whole process on one core (rendering.pin_to_one_core)
    "-awake": (KEEP_AWAKE_ENV, "1"),  # helpers keep the cores awake while envs step (pz_activetrack.rendering.awake)
    "-noawake": (KEEP_AWAKE_ENV, "0"),  # no helpers (the default, also when the caller's environment sets 1)
}


def split_part(part: str) -> tuple[str, dict[str, str]]:
    """The part without its suffixes, and the environment they set."""
    env = {}
    for suffix, (name, value) in SUFFIX_ENV.items():
        if part.endswith(suffix):
            part = part.removesuffix(suffix)
            env[name] = value
    return part, env


def known_part(part: str) -> bool:
    base = split_part(part)[0]
    return base in PARTS or any(re.fullmatch(pattern, base) for pattern in PART_PATTERNS)

PROG = "python -m benchmarks.bench"


def floor_loop(shader: str):
    """A timed loop of one physics step + one camera frame (rendered and read back) on the env's own scene."""
    world = TrackingWorld(EnvConfig.from_kwargs(camera={"shader": shader}))
    world.reset(np.random.default_rng(0))
    scene, camera = world.scene, world.camera

    def loop(n: int) -> float:
        start = time.perf_counter()
        for _ in range(n):
            scene.step()
            scene.update_render()
            camera.take_picture()
            camera.get_picture(world.picture_name)
        return time.perf_counter() - start

    return loop, world.close


def _action_pool(space, size: int = 1024, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    n = getattr(space, "n", None)
    return [int(rng.integers(n)) if n else rng.uniform(-1, 1, 2).astype(np.float32) for _ in range(size)]


def env_loop(shader: str, action_type: str = "discrete"):
    """A timed loop of ``parallel_env().step``, both agents acting, resets at episode end."""
    env = pz_activetrack.parallel_env(camera={"shader": shader}, action_type=action_type)
    tracker = _action_pool(env.action_space("tracker_0"))
    target = [a * 0.5 for a in _action_pool(env.action_space("target_0"), seed=1)]
    env.reset(seed=0)

    def loop(n: int) -> float:
        start = time.perf_counter()
        for i in range(n):
            if not env.agents:
                env.reset()
            env.step({"tracker_0": tracker[i % 1024], "target_0": target[i % 1024]})
        return time.perf_counter() - start

    def reset_ms(count: int = 200) -> float:
        start = time.perf_counter()
        for seed in range(count):
            env.reset(seed=seed)
        return (time.perf_counter() - start) / count * 1000

    return loop, reset_ms, env.close


def measure_shader(shader: str, steps: int, warmup: int, rounds: int) -> dict:
    """Floor and env rates in alternating rounds (medians), and the reset cost."""
    floor, close_floor = floor_loop(shader)
    env, reset_ms, close_env = env_loop(shader)
    floor(warmup)
    env(warmup)
    per_round = max(1, steps // rounds)
    floor_rates, env_rates = [], []
    for _ in range(rounds):
        floor_rates.append(per_round / floor(per_round))
        env_rates.append(per_round / env(per_round))
    result = {
        "floor_steps_per_s": float(np.median(floor_rates)),
        "steps_per_s": float(np.median(env_rates)),
        "ratio_to_floor": float(np.median(np.array(env_rates) / np.array(floor_rates))),
        "reset_ms": reset_ms(),
    }
    close_env()
    close_floor()
    return result


def _timed(step, steps: int, warmup: int, per_call: int = 1) -> float:
    for _ in range(max(1, warmup // per_call)):
        step()
    calls = max(1, steps // per_call)
    start = time.perf_counter()
    for _ in range(calls):
        step()
    return calls * per_call / (time.perf_counter() - start)


def measure_wrapper(steps: int, warmup: int, setup: str = "setup1") -> dict:
    """The tracker-only env of ``setup`` (its scripted targets and distractors included), every
    tracker acting at random; env steps/s."""
    env = setups.make_env(setup)
    pool = _action_pool(env.action_space(env.possible_agents[0]))
    env.reset(seed=0)
    state = {"i": 0}

    def step():
        if not env.agents:
            env.reset()
        i = state["i"]
        env.step({agent: pool[(i + 7 * k) % 1024] for k, agent in enumerate(env.agents)})
        state["i"] += 1

    rate = _timed(step, steps, warmup)
    env.close()
    return {"steps_per_s": rate}


def measure_steered(steps: int, warmup: int, setup: str) -> dict:
    """The tracker-only env of ``setup`` with every tracker steered by the privileged PI
    controller (a tracker that keeps its target: episodes run their full length); env
    steps/s and the mean episode length (steps) over the run."""
    env = setups.make_env(setup)
    controllers = {agent: PrivilegedTracker(env.unwrapped.config) for agent in env.possible_agents}
    _, infos = env.reset(seed=0)
    state = {"infos": infos, "steps": 0, "episodes": 1}

    def step():
        if not env.agents:
            _, state["infos"] = env.reset()
            state["episodes"] += 1
            for controller in controllers.values():
                controller.reset()
        infos = state["infos"]
        state["infos"] = env.step({agent: controllers[agent].act(infos[agent]) for agent in env.agents})[4]
        state["steps"] += 1

    rate = _timed(step, steps, warmup)
    env.close()
    return {"steps_per_s": rate, "steps_per_episode": state["steps"] / state["episodes"]}


def measure_supersuit(n_envs: int, steps: int, warmup: int) -> dict:
    venv = make_vec_env("setup1", {"action_type": "discrete"}, n_envs=n_envs, n_cpus=n_envs, seed=0)
    return _vector_rate(venv, venv.action_space, n_envs, steps, warmup)


def measure_arenas(num_envs: int, steps: int, warmup: int) -> dict:
    venv = ArenaBatch("setup1", num_envs=num_envs, seed=0)
    return _vector_rate(venv, venv.single_action_space, num_envs, steps, warmup)


def _vector_rate(venv, action_space, n_envs: int, steps: int, warmup: int) -> dict:
    """Total env steps/s of a vector env stepped with random actions; closes it."""
    venv.reset()
    pool = _action_pool(action_space)

    def step():
        venv.step(np.array([pool[np.random.randint(1024)] for _ in range(n_envs)]))

    rate = _timed(step, steps, warmup, per_call=n_envs)
    venv.close()
    return {"steps_per_s": rate}


def measure_train(n_envs: int, steps: int, backend: str = "supersuit", precision: str = "float32") -> dict:
    """PPO with the paper's settings (1000 env steps per rollout in all), updates included;
    SuperSuit copies in ``n_envs`` processes, ``n_envs`` arenas in this process, or
    ``n_envs`` envs in the vector env's default worker processes."""
    seed_everything(0)
    n_cpus = n_envs if backend == "supersuit" else 1
    cfg = dataclasses.replace(TrainConfig(), n_envs=n_envs, n_cpus=n_cpus, n_steps=1000 // n_envs, vec_backend=backend,
                              cnn_precision=precision)
    venv = make_vec_env(cfg.setup, cfg.env_kwargs(), n_envs, n_cpus, seed=0, backend=backend)
    model = build_model(cfg, venv, None)
    model.learn(1000)  # warm-up: one rollout and one update
    spent = {"collect_rollouts": 0.0, "train": 0.0}  # where the time goes: rollouts vs PPO updates
    for name in spent:
        method = getattr(model, name)

        def timed(*args, _method=method, _name=name, **kwargs):
            began = time.perf_counter()
            try:
                return _method(*args, **kwargs)
            finally:
                spent[_name] += time.perf_counter() - began

        setattr(model, name, timed)
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    rate = steps / (time.perf_counter() - start)
    venv.close()
    return {"steps_per_s": rate, "rollout_s_per_1000_steps": spent["collect_rollouts"] / steps * 1000,
            "update_s_per_1000_steps": spent["train"] / steps * 1000}


def run_part(part: str, steps: int, warmup: int, rounds: int, train_steps: int, window_s: float = 5.0) -> dict:
    """Measure one part in this process (see module docstring)."""
    name, part = part, split_part(part)[0]  # suffixes act through the environment (_in_child)
    vector = re.fullmatch(r"vector-(async-)?(\d+)x(\d+)(-nopin)?(-nobatch)?", part)
    if vector:
        result = measure_vector(int(vector[2]), int(vector[3]), warmup, window_s, pin=not vector[4],
                                asynchronous=bool(vector[1]), batch_scheduling=not vector[5])
    elif arena_processes := re.fullmatch(r"(arenas|lockstep)-(\d+)x(\d+)", part):
        result = measure_arena_processes(int(arena_processes[2]), int(arena_processes[3]), warmup, window_s,
                                         lockstep=arena_processes[1] == "lockstep")
    elif part.startswith("independent-"):
        result = measure_independent(int(part.split("-")[1]), warmup, window_s)
    elif part in ("minimal", "default"):
        result = measure_shader(part, steps, warmup, rounds)
    elif part == "wrapper":
        result = measure_wrapper(steps, warmup)
    elif part.startswith("level-"):
        result = measure_wrapper(steps, warmup, part.removeprefix("level-"))
    elif part.startswith("steered-"):
        result = measure_steered(steps, warmup, part.removeprefix("steered-"))
    elif part.startswith("supersuit-"):
        result = measure_supersuit(int(part.split("-")[1]), steps, warmup)
    elif part.startswith("arenas-"):
        result = measure_arenas(int(part.split("-")[1]), steps, warmup)
    elif part.startswith("train-"):  # train[-bf16][-workers]-N
        words = part.split("-")
        backend = "workers" if "workers" in words else "supersuit"
        result = measure_train(int(words[-1]), train_steps, backend=backend,
                               precision="bfloat16" if "bf16" in words else "float32")
    else:
        raise ValueError(f"unknown part {part!r}; choose from {PARTS}")
    peak_kb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
               + resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
    return {"part": name, **result, "peak_rss_mb": peak_kb / 1024}


def _in_child(part: str, args) -> dict:
    cmd = [sys.executable, "-m", "benchmarks.bench", "--child", part, "--steps", str(args.steps),
           "--warmup", str(args.warmup), "--rounds", str(args.rounds), "--train-steps", str(args.train_steps),
           "--window", str(args.window)]
    done = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, **split_part(part)[1]})
    if done.returncode != 0:
        return {"part": part, "error": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "failed"}
    return json.loads(done.stdout.strip().splitlines()[-1])


def summarize(rounds: list[list[dict]]) -> list[dict]:
    """One row per part: the median over the rounds of each number, and the median of the
    per-round ratios to the reference (``independent-N``) where a round measured it."""
    rows = []
    for i, first in enumerate(rounds[0]):
        runs = [r[i] for r in rounds if "error" not in r[i]]
        if not runs:
            rows.append(first)
            continue
        row = {key: (float(np.median([run[key] for run in runs])) if isinstance(value, (int, float)) else value)
               for key, value in runs[0].items()}
        ratios = [run["steps_per_s"] / ref["steps_per_s"] for r in rounds for run, ref in [(r[i], _reference(r))]
                  if ref is not None and "error" not in run]
        if ratios:
            row["ratio_to_reference"] = float(np.median(ratios))
            row["ratios_to_reference"] = ratios
        row["rounds"] = [run["steps_per_s"] for run in runs]
        rows.append(row)
    return rows


def _reference(round_rows: list[dict]) -> dict | None:
    return next((r for r in round_rows if r["part"].startswith("independent-") and "error" not in r), None)


def to_markdown(rows: list[dict], device: str) -> str:
    floor = next((r["floor_steps_per_s"] for r in rows if r["part"] == "minimal" and "error" not in r), None)
    reference = next((r["part"] for r in rows if r["part"].startswith("independent-") and "error" not in r), None)
    threads = os.environ.get("LP_NUM_THREADS", "0 (pz_activetrack default)")
    halt_poll = guest_halt_poll_ns()
    polling = "" if halt_poll is None else f", guest halt polling {halt_poll} ns"
    lines = [f"Machine: {platform.machine()}, {_cores()} cores, Python {platform.python_version()}, "
             f"Vulkan device: {device}, LP_NUM_THREADS={threads}{polling}",
             "",
             f"| part | steps/s | / floor (minimal) | / {reference or 'independent'} (same round) "
             "| floor steps/s (same process) | reset (ms) | peak RSS (MB) | PPO update + rollout (s per 1000 steps) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['part']} | failed: {r['error']} | | | | | | |")
            continue
        ratio = r.get("ratio_to_floor") or (r["steps_per_s"] / floor if floor else None)
        ratio_s = "" if ratio is None else f"{ratio:.2f}"
        reference_s = f"{r['ratio_to_reference']:.2f}" if "ratio_to_reference" in r else ""
        floor_s = f"{r['floor_steps_per_s']:.0f}" if "floor_steps_per_s" in r else ""
        reset_s = f"{r['reset_ms']:.2f}" if "reset_ms" in r else ""
        split_s = (f"{r['update_s_per_1000_steps']:.1f} + {r['rollout_s_per_1000_steps']:.1f}"
                   if "update_s_per_1000_steps" in r else "")
        lines.append(f"| {r['part']} | {r['steps_per_s']:.0f} | {ratio_s} | {reference_s} | {floor_s} | {reset_s} | "
                     f"{r['peak_rss_mb']:.0f} | {split_s} |")
    return "\n".join(lines)


@dataclass(frozen=True)
class BenchCommand(OutputOptions):
    """Throughput of the simulator, the env, its wrappers, vector envs and PPO training (see the module
    docstring of benchmarks.bench)."""

    parts: tuple[str, ...] = PARTS
    """what to measure (default: all): the names listed in the module docstring, any numbers in the
    patterns (e.g. independent-4, vector-16x2, train-workers-8), suffixes -ompactive / -follow / -pin / -awake"""
    steps: int = 5000
    """timed env steps per part"""
    warmup: int = 300
    """untimed warm-up steps (shader compile)"""
    rounds: int = 10
    """alternating floor/env rounds"""
    train_steps: int = 3000
    """timed PPO env steps"""
    window: float = 5.0
    """seconds each independent-N / vector-* part steps for"""
    repeat: int = 1
    """run the parts this many times, interleaved, and report medians"""
    out: Path | None = None
    """write the results as JSON here"""
    child: str | None = None
    """measure only this part, in this process, and print its result as JSON (what each part's fresh
    process runs)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("steps", "warmup", "rounds", "train_steps", "repeat"):
            if getattr(self, name) < 1:
                raise ConfigError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        if self.window <= 0:
            raise ConfigError(f"--window must be > 0 seconds, got {self.window}")
        unknown = sorted(part for part in (*self.parts, *([self.child] if self.child else [])) if not known_part(part))
        if unknown:
            raise ConfigError(f"unknown parts {unknown}; choose from {PARTS} or the patterns {PART_PATTERNS}, "
                              f"optionally with a suffix of {tuple(SUFFIX_ENV)}")


def main(argv: list[str] | None = None) -> int:
    def body(args: list[str]) -> int:
        c = parse(BenchCommand, args, PROG)
        if c.child:
            print(json.dumps(run_part(c.child, c.steps, c.warmup, c.rounds, c.train_steps, c.window)))
            return 0
        if c.out:
            check_writable_file(c.out)
        get_renderer()  # no Vulkan device: one error now, not one per part (the parts run in subprocesses)
        device = device_name()
        jobs = [part for _ in range(c.repeat) for part in c.parts]
        results = [_in_child(part, c) for part in progress_bar(jobs, desc="benchmark", unit="part")]
        rounds = [results[r * len(c.parts):(r + 1) * len(c.parts)] for r in range(c.repeat)]
        rows = summarize(rounds)
        table = to_markdown(rows, device)
        if c.out:
            write_json_atomic(c.out, {"device": device, "machine": platform.machine(), "cores": _cores(),
                                      "steps": c.steps, "train_steps": c.train_steps, "window_s": c.window,
                                      "repeat": c.repeat, "results": rows, "markdown": table})
            info(table)
        else:
            print(table)  # the result itself: it goes nowhere else
        return 0

    return run_main(PROG, body, argv)


if __name__ == "__main__":
    sys.exit(main())

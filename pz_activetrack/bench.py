"""Environment throughput against the raw SAPIEN floor: ``python -m pz_activetrack.bench``.

For each camera shader, in one run:

* **floor**: a bare SAPIEN loop on the same scene (arena, two e-pucks, tracker camera):
  one physics step, ``update_render``, one 64 x 64 picture and the colour readback;
* **env**: ``parallel_env().step`` with both agents acting (random actions), the
  tracker camera rendered, rewards, infos and the target's IR sensing included, with
  ``reset`` at episode ends.

Prints a Markdown table and writes it with the raw numbers as JSON (``--out``). Rates
drift on shared machines; the ratio env/floor is the figure to quote.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np


def floor_loop(shader: str):
    """A timed loop of one physics step + one camera frame on the env's own scene."""
    from .config import EnvConfig
    from .world import TrackingWorld

    world = TrackingWorld(EnvConfig.from_kwargs(camera={"shader": shader}))
    world.reset(np.random.default_rng(0))
    scene, camera = world.scene, world.camera

    def loop(n: int) -> float:
        start = time.perf_counter()
        for _ in range(n):
            scene.step()
            scene.update_render()
            camera.take_picture()
            camera.get_picture("Color")
        return time.perf_counter() - start

    return loop, world.close


def env_loop(shader: str, action_type: str = "discrete"):
    """A timed loop of ``parallel_env().step``, both agents acting, resets at episode end.

    Actions are pre-drawn; the tracker keeps the target in view with probability high
    enough that resets are a small share (they are timed separately)."""
    import pz_activetrack

    env = pz_activetrack.parallel_env(camera={"shader": shader}, action_type=action_type)
    rng = np.random.default_rng(0)
    n_actions = getattr(env.action_space("tracker_0"), "n", None)
    pool = [
        {"tracker_0": int(rng.integers(n_actions)) if n_actions else rng.uniform(-1, 1, 2).astype(np.float32),
         "target_0": rng.uniform(-0.5, 0.5, 2).astype(np.float32)}
        for _ in range(1024)
    ]
    env.reset(seed=0)

    def loop(n: int) -> float:
        start = time.perf_counter()
        for i in range(n):
            if not env.agents:
                env.reset()
            env.step(pool[i % 1024])
        return time.perf_counter() - start

    def reset_ms(count: int = 200) -> float:
        start = time.perf_counter()
        for seed in range(count):
            env.reset(seed=seed)
        return (time.perf_counter() - start) / count * 1000

    return loop, reset_ms, env.close


def measure(shader: str, steps: int, warmup: int, rounds: int) -> dict:
    """Floor and env rates, measured in alternating rounds (the median of each), so that
    drift in the machine's speed hits both alike."""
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
        "shader": shader,
        "floor_steps_per_s": float(np.median(floor_rates)),
        "env_steps_per_s": float(np.median(env_rates)),
        "ratio": float(np.median(np.array(env_rates) / np.array(floor_rates))),
        "reset_ms": reset_ms(),
    }
    close_env()
    close_floor()
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="timed steps per measurement (default 5000)")
    parser.add_argument("--warmup", type=int, default=300, help="untimed warm-up steps (shader compile)")
    parser.add_argument("--rounds", type=int, default=10, help="alternating floor/env rounds (default 10)")
    parser.add_argument("--shaders", nargs="+", default=["minimal", "default"], choices=["minimal", "default"])
    parser.add_argument("--out", type=Path, default=None, help="write the results as JSON here")
    args = parser.parse_args(argv)

    from tqdm import tqdm

    from .atomic import write_json_atomic
    from .rendering import device_name

    rows = []
    for shader in tqdm(args.shaders, desc="benchmark", unit="shader"):
        rows.append(measure(shader, args.steps, args.warmup, args.rounds))
    device = device_name()
    lines = [
        f"Machine: {platform.processor() or platform.machine()}, {platform.python_version()}, "
        f"Vulkan device: {device}",
        "",
        "| shader | SAPIEN floor (steps/s) | env step (steps/s) | env / floor (median of rounds) | reset (ms) |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['shader']} | {r['floor_steps_per_s']:.0f} | {r['env_steps_per_s']:.0f} | "
                     f"{r['ratio']:.2f} | {r['reset_ms']:.2f} |")
    print("\n".join(lines))
    if args.out:
        write_json_atomic(args.out, {"device": device, "steps": args.steps, "results": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Where one env step's time goes on the stepping thread: ``python -m benchmarks.phases``.

Steps the tracker-only env of each of ``--setups`` in alternating rounds (``--rounds`` of
``--round-steps`` steps each, after ``--warmup``), once with random tracker actions and once
with every tracker steered by the privileged controller (episodes then last their full
length, so resets hardly count), and splits each step into its parts on the stepping thread:

* ``actions_physics``: :meth:`ActiveTrackingEnv.begin_step` up to the frame request: the
  action checks, the distractors' policies, the drive and the physics sub-steps;
* ``frame_submit``: ``update_render`` and every camera's ``take_picture``;
* ``window``: what the env computes while the frame renders: the frame's pixel noise
  (randomised levels), the geometry, rewards, the targets' and distractors' observations and
  the sight lines;
* ``frame_wait``: ``get_picture`` (the wait for the renderer, and the readback);
* ``read_camera_model``: the rest of reading the frame: its RGB, the mask counts, the camera
  model (blur, noise, JPEG);
* ``finish``: the lost rule, rewards and infos after the frame;
* ``wrapper``: the tracker-only wrapper around the env: the target's scripted policy;
* ``reset``: resets, per step; ``caller``: choosing the actions (controller or action pool).

The frame renders while ``window`` runs: a step costs about every part but ``window``, plus
the longer of ``window`` and the render itself. ``frame_wait`` is what the render took beyond
``window``.

Then the frame alone, in one scene of each setup 30 steps into seed 0's episode:
``take_picture`` and ``get_picture`` back to back, nothing else running (median of
``--frames`` frames), as it is and with each group of visuals hidden (the floor, the walls,
the obstacles, the target, the distractors), in alternating rounds: what each group adds to
the renderer's work. Hiding a visual leaves the later frames as fast as before
(:mod:`benchmarks.scene_edits`).

The timing wraps methods of the one env it builds (its world's ``request_view`` and
``read_views``, and the world module's ``read_rgba`` and ``camera_noise`` while it runs);
the package is otherwise untouched, and the steps are the env's own.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from sapien import render

from pz_activetrack import setups
from pz_activetrack import world as world_module
from pz_activetrack.atomic import write_json_atomic
from pz_activetrack.cli import OutputOptions, check_writable_file, info, parse, run_main
from pz_activetrack.controllers import PrivilegedTracker
from pz_activetrack.exceptions import ConfigError
from train.config import SetupName

PROG = "python -m benchmarks.phases"
PHASES = ("actions_physics", "frame_submit", "window", "frame_wait", "read_camera_model", "finish", "wrapper",
          "reset", "caller")
MODES = ("random", "steered")
# groups of visuals hidden in the frame-only part, by their entities' names
VISUAL_GROUPS: dict[str, Callable[[str], bool]] = {
    "floor": lambda name: name == "floor",
    "walls": lambda name: name.startswith("wall_"),
    "obstacles": lambda name: name.startswith("obstacle"),
    "target": lambda name: name.startswith("target_"),
    "distractors": lambda name: name.startswith(world_module.DISTRACTOR_PREFIX),
}
FRAME_STEPS = 30  # steps into the episode before the frame-only part (the robots in view)


@dataclass(frozen=True)
class PhasesCommand(OutputOptions):
    """The parts of an env step on the stepping thread, and what each group of visuals adds
    to a frame (see the module docstring of benchmarks.phases)."""

    setups: tuple[SetupName, ...] = ("setup2", "crowd_test")
    """the setups compared, stepped in alternating rounds"""
    rounds: int = 3
    """rounds per setup and mode"""
    round_steps: int = 1500
    """timed env steps per round"""
    warmup: int = 300
    """env steps before the first round of each env"""
    frames: int = 200
    """frames per visual group and round in the frame-only part (0: skip it)"""
    out: Path = Path("benchmarks/results/phases.json")
    """the JSON file written"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.setups:
            raise ConfigError("--setups needs at least one setup")
        if self.rounds < 1 or self.round_steps < 1 or self.warmup < 0 or self.frames < 0:
            raise ConfigError("--rounds and --round-steps must be >= 1, --warmup and --frames >= 0")


class _StepClock:
    """Times the parts of every step of one tracker-only env (module docstring)."""

    def __init__(self, env, mode: str) -> None:
        self.env, self.mode = env, mode
        self.inner = env.unwrapped
        self.world = self.inner._world
        self.totals = dict.fromkeys(PHASES, 0.0)
        self.steps = self.resets = 0
        self._marks: dict[str, float] = {}
        self._sums = {"noise": 0.0, "read": 0.0}  # s in the world module's functions, this step
        # installed in the world module while this clock runs (module docstring)
        self._module_timers = {"camera_noise": self._summing(world_module.camera_noise, "noise"),
                               "read_rgba": self._summing(world_module.read_rgba, "read")}
        self._wrap(self.inner, "begin_step", "begin")
        self._wrap(self.inner, "finish_step", None, "finish_end")
        self._wrap(self.world, "request_view", "request", "request_end")
        self._wrap(self.world, "read_views", "read", "read_end")
        self.controllers = {agent: PrivilegedTracker(self.inner.config) for agent in env.possible_agents}
        space = env.action_space(env.possible_agents[0])
        space.seed(0)
        self.pool = [space.sample() for _ in range(1024)]
        _, self.infos = env.reset(seed=0)

    def _wrap(self, owner, name: str, start: str | None, end: str | None = None) -> None:
        method = getattr(owner, name)
        marks = self._marks

        def timed(*args, **kwargs):
            if start:
                marks[start] = time.perf_counter()
            result = method(*args, **kwargs)
            if end:
                marks[end] = time.perf_counter()
            return result

        setattr(owner, name, timed)  # on this instance only

    def _summing(self, function, slot: str):
        """``function``, adding the time (s) of each call to ``self._sums[slot]``."""
        sums = self._sums

        def timed(*args, **kwargs):
            start = time.perf_counter()
            result = function(*args, **kwargs)
            sums[slot] += time.perf_counter() - start
            return result

        return timed

    def run(self, steps: int, record: bool = True) -> float:
        """``steps`` env steps (resets included), with this clock's timers in the world module
        for their duration; returns their wall time (s)."""
        plain = {name: getattr(world_module, name) for name in self._module_timers}
        for name, timer in self._module_timers.items():
            setattr(world_module, name, timer)
        try:
            return self._run(steps, record)
        finally:
            for name, function in plain.items():
                setattr(world_module, name, function)

    def _run(self, steps: int, record: bool) -> float:
        env, marks, totals, sums = self.env, self._marks, self.totals, self._sums
        begin_wall = time.perf_counter()
        for i in range(steps):
            t0 = time.perf_counter()
            ended = not env.agents
            if ended:
                _, self.infos = env.reset()
                for controller in self.controllers.values():
                    controller.reset()
            t1 = time.perf_counter()
            if self.mode == "steered":
                actions = {agent: self.controllers[agent].act(self.infos[agent]) for agent in env.agents}
            else:
                actions = {agent: self.pool[(i + 7 * k) % 1024] for k, agent in enumerate(env.agents)}
            t2 = time.perf_counter()
            sums["noise"] = sums["read"] = 0.0
            self.infos = env.step(actions)[4]
            t3 = time.perf_counter()
            if not record:
                continue
            self.resets += ended
            totals["reset"] += t1 - t0
            totals["caller"] += t2 - t1
            totals["wrapper"] += (t3 - t2) - (marks["finish_end"] - marks["begin"])
            totals["actions_physics"] += marks["request"] - marks["begin"]
            totals["frame_submit"] += (marks["request_end"] - marks["request"]) - sums["noise"]
            totals["window"] += sums["noise"] + (marks["read"] - marks["request_end"])
            totals["frame_wait"] += sums["read"]
            totals["read_camera_model"] += (marks["read_end"] - marks["read"]) - sums["read"]
            totals["finish"] += marks["finish_end"] - marks["read_end"]
        if record:
            self.steps += steps
        return time.perf_counter() - begin_wall


def frame_costs(setup: str, frames: int, rounds: int) -> dict[str, float]:
    """Median ms of a frame alone in ``setup``'s scene, as it is and with each visual group
    hidden (module docstring), over ``rounds`` alternating rounds."""
    env = setups.make_env(setup)
    env.reset(seed=0)
    space = env.action_space(env.possible_agents[0])
    space.seed(0)
    for _ in range(FRAME_STEPS):
        if not env.agents:
            break
        env.step({agent: space.sample() for agent in env.agents})
    world = env.unwrapped._world
    bodies = {entity.name: body for entity in world.scene.entities
              if (body := entity.find_component_by_type(render.RenderBodyComponent)) is not None}
    groups = {"as it is": []}
    groups.update({f"without the {group}": [b for name, b in bodies.items() if belongs(name)]
                   for group, belongs in VISUAL_GROUPS.items()})
    groups = {label: members for label, members in groups.items() if label == "as it is" or members}
    camera = world.camera
    samples: dict[str, list[float]] = {label: [] for label in groups}
    for _ in range(rounds):
        for label, members in groups.items():
            for body in members:
                body.visibility = 0.0
            world.scene.update_render()
            for _ in range(frames):
                start = time.perf_counter()
                camera.take_picture()
                camera.get_picture(world.picture_name)
                samples[label].append(time.perf_counter() - start)
            for body in members:
                body.visibility = 1.0
    env.close()
    return {label: round(float(np.median(values)) * 1e3, 4) for label, values in samples.items()}


def measure(args: PhasesCommand) -> dict:
    clocks = {(setup, mode): _StepClock(setups.make_env(setup), mode) for mode in MODES for setup in args.setups}
    walls = dict.fromkeys(clocks, 0.0)
    per_round: dict[tuple[str, str], list[float]] = {key: [] for key in clocks}
    try:
        for clock in clocks.values():
            clock.run(args.warmup, record=False)
        for _ in range(args.rounds):
            for key, clock in clocks.items():
                wall = clock.run(args.round_steps)
                walls[key] += wall
                per_round[key].append(args.round_steps / wall)
    finally:
        for clock in clocks.values():
            clock.env.close()
    runs = []
    for (setup, mode), clock in clocks.items():
        steps = clock.steps
        runs.append({
            "setup": setup, "mode": mode, "steps": steps,
            "resets": clock.resets,
            "env_steps_per_s": round(steps / walls[(setup, mode)], 1),
            "env_steps_per_s_rounds": [round(rate, 1) for rate in per_round[(setup, mode)]],
            "wall_ms_per_step": round(1e3 * walls[(setup, mode)] / steps, 4),
            "ms_per_step": {phase: round(1e3 * clock.totals[phase] / steps, 4) for phase in PHASES},
        })
    frames = ({setup: frame_costs(setup, args.frames, args.rounds) for setup in args.setups}
              if args.frames else {})
    return {"runs": runs, "frame_ms": frames, "rounds": args.rounds, "round_steps": args.round_steps,
            "date": time.strftime("%Y-%m-%d")}


def to_markdown(result: dict) -> str:
    runs = result["runs"]
    lines = ["| part (ms per env step) | " + " | ".join(f"`{r['setup']}` {r['mode']}" for r in runs) + " |",
             "|---" * (len(runs) + 1) + "|"]
    for phase in PHASES:
        lines.append(f"| {phase} | " + " | ".join(f"{r['ms_per_step'][phase]:.3f}" for r in runs) + " |")
    lines.append("| wall | " + " | ".join(f"{r['wall_ms_per_step']:.3f}" for r in runs) + " |")
    lines.append("| env steps/s | " + " | ".join(f"{r['env_steps_per_s']:.0f}" for r in runs) + " |")
    if result["frame_ms"]:
        labels = list(dict.fromkeys(label for costs in result["frame_ms"].values() for label in costs))
        lines += ["", "| frame alone (ms) | " + " | ".join(f"`{s}`" for s in result["frame_ms"]) + " |",
                  "|---" * (len(result["frame_ms"]) + 1) + "|"]
        for label in labels:
            lines.append(f"| {label} | " + " | ".join(
                f"{costs[label]:.3f}" if label in costs else "-" for costs in result["frame_ms"].values()) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    def body(args: list[str]) -> int:
        command = parse(PhasesCommand, args, PROG)
        check_writable_file(command.out)
        result = measure(command)
        write_json_atomic(command.out, result)
        info(to_markdown(result))
        return 0

    return run_main(PROG, body, argv)


if __name__ == "__main__":
    sys.exit(main())

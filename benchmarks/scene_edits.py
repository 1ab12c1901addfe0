"""What editing a built scene costs every later camera frame: ``python -m benchmarks.scene_edits``.

A world could dress the scene it has for a new episode (a new floor, light or obstacles)
instead of building a new one. On SAPIEN 3.0 some of those edits leave every later
``take_picture`` of the scene slower, for as long as the scene lives, which is why
:class:`pz_activetrack.world.TrackingWorld` builds a new scene for an episode with a new
obstacle layout or randomised look. This benchmark builds one env of ``--setup`` (a setup
whose scene lasts from episode to episode) per edit below, applies
the edit once after the first reset, steps all of them with the same seeded random actions
in alternating rounds, and reports per edit the wall and CPU time of the tracker camera's
``take_picture`` (the part of the frame spent on the stepping thread) and the env steps/s:

* ``none``: the scene as built;
* ``add_render``: one more entity with a visual added;
* ``remove_physics``: an entity with only a collision shape added and removed;
* ``remove_render``: an entity with a visual added and removed;
* ``hide_render``: an entity with a visual added, with visibility 0;
* ``replace_light``: the light removed and an equal one added (what a randomised episode did);
* ``light_in_place``: the light's colour and direction set on the light the scene has.

The entities are small boxes below the floor, which hides them from the camera, and the
replaced light is equal to the old one, so no edit may change a pixel: the observations of
all envs are compared after every round, and a difference is an error (nothing written).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sapien

from pz_activetrack import setups
from pz_activetrack.atomic import write_json_atomic
from pz_activetrack.cli import OutputOptions, check_writable_file, info, parse, run_main
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.world import TrackingWorld

PROG = "python -m benchmarks.scene_edits"
EDITS = ("none", "add_render", "remove_physics", "remove_render", "hide_render", "replace_light", "light_in_place")
HIDDEN_AT_M = (0.0, 0.0, -0.5)  # below the floor quad: out of every camera's sight
BOX_HALF_M = 0.01


@dataclass(frozen=True)
class SceneEditsCommand(OutputOptions):
    """ms per take_picture after each kind of scene edit (see the module docstring of benchmarks.scene_edits)."""

    setup: str = "setup2"
    """the setup whose env is built once per edit"""
    round_steps: int = 500
    """env steps per env in a row"""
    rounds: int = 6
    """rounds per env, alternating between the envs"""
    seed: int = 0
    """seed of every env's first reset and of the random actions"""
    out: Path = Path("benchmarks/results/scene_edits/scene_edits.json")
    """the JSON file written"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.setup not in setups.SETUPS:
            raise ConfigError(f"unknown setup {self.setup!r}; choose from {sorted(setups.SETUPS)}")
        world = setups.get_setup(self.setup).world
        if world.get("obstacle_field") is not None or world.get("randomization"):
            raise ConfigError(f"setup {self.setup!r} builds a new scene for every episode, which drops the edit at "
                              "its first reset; choose a setup without an obstacle field or randomisation")
        if self.round_steps < 1 or self.rounds < 1:
            raise ConfigError("need --round-steps and --rounds >= 1")


def main(argv: list[str] | None = None) -> int:
    return run_main(PROG, lambda args: measure(parse(SceneEditsCommand, args, PROG)), argv)


class _TimedCamera:
    """A tracker camera whose ``take_picture`` records its wall and thread CPU time."""

    def __init__(self, camera) -> None:
        self._camera = camera
        self.wall_s: list[float] = []
        self.cpu_s: list[float] = []

    def take_picture(self) -> None:
        cpu, wall = time.thread_time(), time.perf_counter()
        self._camera.take_picture()
        self.wall_s.append(time.perf_counter() - wall)
        self.cpu_s.append(time.thread_time() - cpu)

    def __getattr__(self, name):
        return getattr(self._camera, name)


def _box(world: TrackingWorld, visual: bool, name: str) -> sapien.Entity:
    builder = world.scene.create_actor_builder()
    builder.add_box_collision(half_size=[BOX_HALF_M] * 3)
    if visual:
        builder.add_box_visual(half_size=[BOX_HALF_M] * 3)
    builder.set_initial_pose(sapien.Pose(list(HIDDEN_AT_M)))
    return builder.build_static(name=name)


def apply_edit(world: TrackingWorld, edit: str) -> None:
    """Edit ``world``'s built scene once as ``edit`` says (module docstring)."""
    scene = world.scene
    if edit in ("add_render", "hide_render"):
        entity = _box(world, True, f"scene_edits_{edit}")
        if edit == "hide_render":
            entity.find_component_by_type(sapien.render.RenderBodyComponent).visibility = 0.0
    elif edit in ("remove_physics", "remove_render"):
        scene.remove_entity(_box(world, edit == "remove_render", f"scene_edits_{edit}"))
    elif edit in ("replace_light", "light_in_place"):
        light = world._light
        direction = light.entity_pose.to_transformation_matrix()[:3, 0].tolist()  # it shines along its x axis
        if edit == "replace_light":
            color = list(light.color)
            scene.remove_light(light)
            world._light = scene.add_directional_light(direction, color)
        else:
            light.color = list(light.color)
            light.entity_pose = sapien.Pose([0, 0, 0], sapien.math.shortest_rotation([1, 0, 0], direction))
    elif edit != "none":
        raise ConfigError(f"unknown edit {edit!r}; choose from {EDITS}")


def measure(args: SceneEditsCommand) -> int:
    check_writable_file(args.out)
    envs, cameras = {}, {}
    for edit in EDITS:
        env = setups.make_parallel_env(args.setup)
        env.reset(seed=args.seed)
        world = env.unwrapped._world
        apply_edit(world, edit)
        world.cameras = {name: _TimedCamera(camera) for name, camera in world.cameras.items()}
        envs[edit], cameras[edit] = env, world.cameras
    spaces = {agent: envs["none"].action_space(agent) for agent in envs["none"].possible_agents}
    for space in spaces.values():
        space.seed(args.seed)
    steps = args.round_steps * args.rounds
    actions = [{agent: space.sample() for agent, space in spaces.items()} for _ in range(steps)]
    seconds = dict.fromkeys(EDITS, 0.0)
    mismatches = []
    for r in range(args.rounds):
        last = {}
        for edit in EDITS if r % 2 == 0 else EDITS[::-1]:
            env = envs[edit]
            start = time.perf_counter()
            for t in range(r * args.round_steps, (r + 1) * args.round_steps):
                if not env.agents:
                    env.reset()
                obs = env.step({agent: actions[t][agent] for agent in env.agents})[0]
            seconds[edit] += time.perf_counter() - start
            last[edit] = obs
        reference = last["none"]
        mismatches += [f"{edit} (round {r})" for edit in EDITS if not _same(last[edit], reference)]
    for env in envs.values():
        env.close()
    if mismatches:
        raise RuntimeError(f"observations differ from the unedited scene's: {', '.join(mismatches)}; nothing written")
    result = {"date": time.strftime("%Y-%m-%d"), "setup": args.setup, "steps_per_edit": steps, "edits": {
        edit: {"take_picture_us_median": float(np.median(_all(cameras[edit], "wall_s"))) * 1e6,
               "take_picture_cpu_us_mean": float(np.mean(_all(cameras[edit], "cpu_s"))) * 1e6,
               "env_steps_per_s": steps / seconds[edit]}
        for edit in EDITS}}
    write_json_atomic(args.out, result)
    info(result)
    return 0


def _all(timed: dict[str, _TimedCamera], field: str) -> list[float]:
    return [value for camera in timed.values() for value in getattr(camera, field)]


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


if __name__ == "__main__":
    raise SystemExit(main())

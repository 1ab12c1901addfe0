"""Frame time of the tracker camera's shader with and without image-based lighting: ``python -m benchmarks.lighting``.

The camera shader derived from SAPIEN's ``minimal`` one (:mod:`pz_activetrack.mask_shader`)
leaves out the image-based lighting: the two environment cube-map lookups per fragment add
exactly zero in scenes without an environment map, as every scene of the package is. This
benchmark measures what leaving them out saves and checks that it changes no pixel: for each
of ``--setups`` it builds the setup's world for ``--scenes`` seeded start poses (driven a few
random steps), mounts a second camera on the tracker next to the world's own, with the same
pose and intrinsics but drawn by the derived shader *with* the lighting terms, and renders
``--block`` frames (render + readback) with each camera in turn, ``--blocks`` times. Every
frame of the two cameras is compared byte for byte.

Then, for each of ``--env-setups``, what it gives a whole env step: two tracker-only envs
of the setup in this process, one of them built (and reset) with the lighting kept
(:func:`pz_activetrack.mask_shader.shader_override`), stepped with the same seeded random
actions (resets included) in alternating rounds of ``--env-round`` steps, ``--env-rounds``
each; their observations are compared at the end of every round.

Prints, and writes as JSON, ms per frame and env steps/s per shader and their ratios per
setup; exits with an error, writing nothing, if any frame or observation differs.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pz_activetrack import mask_shader, setups
from pz_activetrack.atomic import write_json_atomic
from pz_activetrack.cli import OutputOptions, check_writable_file, info, parse, run_main
from pz_activetrack.config import EnvConfig
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.mask_shader import read_rgba
from pz_activetrack.rendering import set_camera_shader
from pz_activetrack.world import TRACKER, TrackingWorld

PROG = "python -m benchmarks.lighting"
VARIANTS = ("without", "with")  # image-based lighting left out (the package's shader) / kept


@dataclass(frozen=True)
class LightingCommand(OutputOptions):
    """ms per camera frame with the package's shader and with the same shader keeping SAPIEN's
    image-based lighting (see the module docstring of benchmarks.lighting)."""

    setups: tuple[str, ...] = ("setup1", "setup2", "obstacles", "crowd_test")
    """setups whose worlds are rendered"""
    scenes: int = 3
    """start poses (seeds 0, 1, ...) per setup"""
    drive_steps: int = 20
    """random physics steps after each start, so that robots are seen at various distances"""
    block: int = 200
    """frames per camera in a row"""
    blocks: int = 6
    """blocks per camera and scene, alternating"""
    env_setups: tuple[str, ...] = ("setup2", "crowd_test")
    """setups whose tracker-only envs are stepped with each shader (none: skip)"""
    env_round: int = 1000
    """env steps per round"""
    env_rounds: int = 6
    """rounds per shader, alternating"""
    out: Path = Path("benchmarks/results/lighting/lighting.json")
    """the JSON file written"""

    def __post_init__(self) -> None:
        super().__post_init__()
        unknown = [s for s in (*self.setups, *self.env_setups) if s not in setups.SETUPS]
        if unknown:
            raise ConfigError(f"unknown setup(s) {unknown}; choose from {sorted(setups.SETUPS)}")
        if (self.scenes < 1 or self.drive_steps < 0 or self.block < 1 or self.blocks < 1 or self.env_round < 1
                or self.env_rounds < 1):
            raise ConfigError("need --scenes, --block, --blocks, --env-round and --env-rounds >= 1, --drive-steps >= 0")


def main(argv: list[str] | None = None) -> int:
    return run_main(PROG, lambda args: measure(parse(LightingCommand, args, PROG)), argv)


def with_lighting_shader() -> Path:
    """The folder of the package's ``minimal``-derived shader with the image-based lighting kept."""
    edits = tuple(e for e in mask_shader.EDITS["minimal"] if e[1] != mask_shader.IMAGE_BASED_LIGHTING)
    if len(edits) == len(mask_shader.EDITS["minimal"]):
        raise ConfigError("the package's camera shader no longer leaves out the image-based lighting; "
                          "nothing to compare")
    sources = mask_shader.derive_sources(mask_shader.sapien_shader_root() / "minimal", "minimal", edits)
    if sources is None:
        raise ConfigError("the installed SAPIEN's minimal shader cannot be edited (see pz_activetrack.mask_shader)")
    return mask_shader.write_shader("minimal", sources)


def _frame(world: TrackingWorld, camera) -> np.ndarray:
    world.scene.update_render()
    camera.take_picture()
    return read_rgba(camera, world.picture_name)


def _second_camera(world: TrackingWorld, shader: Path):
    """A camera on the tracker with the world camera's pose and intrinsics, drawn by ``shader``."""
    own = world.camera
    set_camera_shader(str(shader))
    camera = world.scene.add_mounted_camera("lighting_benchmark_camera", world.robots[TRACKER].entity,
                                            own.local_pose, own.width, own.height, own.fovy, own.near, own.far)
    camera.set_perspective_parameters(own.near, own.far, own.fx, own.fy, own.cx, own.cy, own.skew)
    return camera


def measure(args: LightingCommand) -> int:
    check_writable_file(args.out)
    shader = with_lighting_shader()
    mismatches: list[str] = []
    result = {"date": time.strftime("%Y-%m-%d"), "frames_per_shader_and_setup": args.block * args.blocks * args.scenes,
              "setups": _frames(args, shader, mismatches),
              "env_steps_per_shader_and_setup": args.env_round * args.env_rounds,
              "envs": {name: _envs(name, args, shader, mismatches) for name in args.env_setups}}
    if mismatches:
        raise RuntimeError(f"frames differ between the two shaders ({', '.join(mismatches)}): the image-based "
                           "lighting is not zero in these scenes; nothing written")
    write_json_atomic(args.out, result)
    info(result)
    return 0


def _frames(args: LightingCommand, shader: Path, mismatches: list[str]) -> dict:
    """ms per frame of the two cameras in each setup's driven scenes."""
    results = {}
    for name in args.setups:
        spent = dict.fromkeys(VARIANTS, 0.0)
        frames = 0
        for seed in range(args.scenes):
            world = TrackingWorld(EnvConfig.from_kwargs(**setups.env_kwargs(name)))
            rng = np.random.default_rng(seed)
            world.reset(rng)
            if world.picture_name != mask_shader.PACKED_PICTURE:
                raise ConfigError(f"{name} does not render with the package's one-pass shader; nothing to compare")
            limit = world.config.epuck.max_wheel_speed_rad_s
            for _ in range(args.drive_steps):
                world.step({robot: tuple(rng.uniform(-limit, limit, 2)) for robot in world.robots})
            cameras = {"without": world.camera, "with": _second_camera(world, shader)}
            for camera in cameras.values():
                for _ in range(20):  # pipelines, caches
                    _frame(world, camera)
            if not np.array_equal(_frame(world, cameras["without"]), _frame(world, cameras["with"])):
                mismatches.append(f"{name} seed {seed}")
            for block in range(args.blocks * 2):
                variant = _variant(block)
                start = time.perf_counter()
                for _ in range(args.block):
                    _frame(world, cameras[variant])
                spent[variant] += time.perf_counter() - start
            frames += args.block * args.blocks
            world.close()
        ms = {v: round(spent[v] / frames * 1000, 4) for v in VARIANTS}
        results[name] = {"ms_per_frame": ms, "ms_without_over_with": round(ms["without"] / ms["with"], 3)}
    return results


def _envs(name: str, args: LightingCommand, shader: Path, mismatches: list[str]) -> dict:
    """Env steps/s of two tracker-only envs of ``name``, one per shader, in alternating rounds."""
    envs, spaces, last = {}, {}, {}
    for variant in VARIANTS:
        envs[variant] = setups.make_env(name)
        spaces[variant] = envs[variant].unwrapped.action_space(TRACKER)
        spaces[variant].seed(0)
    contexts = {"without": contextlib.nullcontext, "with": lambda: mask_shader.shader_override("minimal", shader)}

    def run(variant: str, steps: int) -> None:
        env = envs[variant]
        for _ in range(steps):
            if not env.agents:
                with contexts[variant]():
                    observations, _ = env.reset()
            else:
                observations = env.step({TRACKER: spaces[variant].sample()})[0]
            last[variant] = observations.get(TRACKER)
        if variant == "with" and envs[variant].unwrapped._world.camera_shader != str(shader):
            raise RuntimeError(f"the {name} env built without the shader it was to compare")

    for variant in VARIANTS:
        with contexts[variant]():
            envs[variant].reset(seed=0)
        run(variant, 100)  # pipelines, caches
    spent = dict.fromkeys(VARIANTS, 0.0)
    try:
        for block in range(args.env_rounds * 2):
            variant = _variant(block)
            start = time.perf_counter()
            run(variant, args.env_round)
            spent[variant] += time.perf_counter() - start
            if block % 2 == 1 and not _same(last["without"], last["with"]):
                mismatches.append(f"{name} env, round {block // 2}")
    finally:
        for env in envs.values():
            env.close()
    rates = {v: round(args.env_round * args.env_rounds / spent[v], 1) for v in VARIANTS}
    return {"env_steps_per_s": rates, "rate_without_over_with": round(rates["without"] / rates["with"], 3)}


def _variant(block: int) -> str:
    """The shader of the ``block``-th block: without, with, with, without, without, with, ...
    (each pair of blocks runs both, the one that ran second going first in the next pair)."""
    return VARIANTS[(block + block // 2) % 2]


def _same(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))


if __name__ == "__main__":
    raise SystemExit(main())

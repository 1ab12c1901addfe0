"""Pictures and render cost of the robots' two appearances (pz_activetrack.sim.epuck_model).

For each appearance it writes three PNGs: a 3/4 close-up of two robots, a top-down view
and the tracker camera's 64 x 64 view (mounted as in the env) of a robot 0.2 m ahead,
enlarged 6 x with nearest neighbour. ``--bench`` times the tracker camera's frame
(``update_render``, ``take_picture``, ``get_picture("Color")``) with five robots in
view, per appearance, interleaving the two so that a load shared with other jobs
affects both alike.

    python scripts/epuck_look.py --out artifacts/look [--shader default] [--bench]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np
import sapien
from PIL import Image
from sapien import render

from pz_activetrack.config import CameraConfig, EpuckSpec
from pz_activetrack.rendering.renderer import get_renderer, set_camera_shader
from pz_activetrack.sim.epuck import TARGET_COLOR, TRACKER_COLOR, Epuck
from pz_activetrack.sim.epuck_model import ROBOT_APPEARANCES
from pz_activetrack.sim.scene import FLOOR_DARK, FLOOR_LIGHT

CLOSE_UP_PX = 512
TRACKER_VIEW_SCALE = 6
# Five robots in the tracker's view for --bench: (x m, y m, yaw rad), tracker at the origin facing +x.
BENCH_ROBOTS = ((0.2, 0.0, 0.6), (0.35, 0.11, 2.0), (0.35, -0.11, -1.0), (0.55, 0.2, 3.0), (0.55, -0.2, -2.2))


def look_at(eye, centre) -> sapien.Pose:
    """Pose of a SAPIEN camera (x forward, z up) at ``eye`` looking at ``centre``."""
    forward = np.asarray(centre, float) - np.asarray(eye, float)
    forward /= np.linalg.norm(forward)
    left = np.cross([0.0, 0.0, 1.0], forward)
    if np.linalg.norm(left) < 1e-9:  # looking straight down: image up = world +x
        left = np.array([0.0, 1.0, 0.0])
    left /= np.linalg.norm(left)
    matrix = np.eye(4)
    matrix[:3, :3] = np.stack([forward, left, np.cross(forward, left)], axis=1)
    matrix[:3, 3] = eye
    return sapien.Pose(matrix)


def make_scene(shader: str) -> sapien.Scene:
    """A scene lit like the env's, on its checkerboard floor (10 cm tiles)."""
    get_renderer()
    set_camera_shader(shader)
    scene = sapien.Scene()
    scene.set_ambient_light([0.45, 0.45, 0.45])
    scene.add_directional_light([0.3, 0.2, -1.0], [0.75, 0.75, 0.75])
    texture = np.empty((2, 2, 4), np.uint8)
    texture[..., 3] = 255
    texture[0, 0, :3] = texture[1, 1, :3] = FLOOR_LIGHT
    texture[0, 1, :3] = texture[1, 0, :3] = FLOOR_DARK
    material = render.RenderMaterial(base_color=[1.0, 1.0, 1.0, 1.0])
    material.base_color_texture = render.RenderTexture2D(texture, "R8G8B8A8Unorm", filter_mode="nearest")
    h, repeats = 2.0, 20.0
    vertices = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], np.float32)
    uvs = np.array([[0, 0], [repeats, 0], [repeats, repeats], [0, repeats]], np.float32)
    normals = np.tile(np.array([0, 0, 1], np.float32), (4, 1))
    body = render.RenderBodyComponent()
    body.attach(render.RenderShapeTriangleMesh(vertices, np.array([[0, 1, 2], [0, 2, 3]], np.uint32), normals,
                                               uvs, material))
    floor = sapien.Entity()
    floor.add_component(body)
    scene.add_entity(floor)
    return scene


def add_robots(scene, appearance: str, poses, spec: EpuckSpec) -> list[Epuck]:
    """The first robot is a tracker, the others targets (their colours differ only in "coloured")."""
    robots = []
    for i, (x, y, yaw) in enumerate(poses):
        robot = Epuck.build(scene, f"robot_{i}", spec, TRACKER_COLOR if i == 0 else TARGET_COLOR,
                            heading_marker=True, appearance=appearance)
        robot.place(x, y, yaw)
        robots.append(robot)
    return robots


def tracker_camera(scene, tracker: Epuck, spec: EpuckSpec, camera: CameraConfig):
    """The tracker's camera, mounted as pz_activetrack.sim.world does."""
    fov_y = 2.0 * math.atan(math.tan(camera.fov_x_rad / 2.0) * camera.height_px / camera.width_px)
    return scene.add_mounted_camera("tracker_camera", tracker.entity, sapien.Pose(list(spec.camera_position_m)),
                                    camera.width_px, camera.height_px, fov_y, camera.near_m, camera.far_m)


def snap(scene, camera) -> np.ndarray:
    scene.update_render()
    camera.take_picture()
    picture = camera.get_picture("Color")
    if picture.dtype != np.uint8:
        picture = (np.clip(picture, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    return np.ascontiguousarray(picture[..., :3])


def pictures(appearance: str, shader: str, out: Path) -> list[Path]:
    spec = EpuckSpec()
    scene = make_scene(shader)
    # a tracker and a target 0.2 m ahead of it, turned to show the tracker its front and side
    robots = add_robots(scene, appearance, [(0.0, 0.0, 0.0), (0.2, 0.0, -2.2)], spec)
    close_up = scene.add_camera("close_up", CLOSE_UP_PX, CLOSE_UP_PX, 0.5, 0.01, 10.0)
    close_up.entity.set_pose(look_at([0.36, -0.45, 0.25], [0.1, 0.0, 0.02]))
    top = scene.add_camera("top", CLOSE_UP_PX, CLOSE_UP_PX, 0.45, 0.01, 10.0)
    top.entity.set_pose(look_at([0.1, 0.0, 0.7], [0.1, 0.0, 0.0]))
    view = tracker_camera(scene, robots[0], spec, CameraConfig())
    small = snap(scene, view)
    images = {
        "close_up": snap(scene, close_up),
        "top": snap(scene, top),
        "tracker_view": np.repeat(np.repeat(small, TRACKER_VIEW_SCALE, axis=0), TRACKER_VIEW_SCALE, axis=1),
    }
    paths = []
    for name, image in images.items():
        path = out / f"{appearance}_{shader}_{name}.png"
        Image.fromarray(image).save(path)
        paths.append(path)
    return paths


def bench(shader: str, frames: int, repeats: int) -> dict[str, dict[str, float]]:
    """Per appearance, ms per 64 x 64 tracker frame with the five BENCH_ROBOTS in view,
    over ``repeats`` runs of ``frames`` frames: median and fastest run, wall and CPU time.
    Lavapipe renders on this process's CPU, so its CPU time is the frame's cost even on a
    machine that other jobs share, where the wall time also counts waiting for a core;
    the fastest run is the one least disturbed."""
    spec = EpuckSpec()
    setups = {}
    for appearance in ROBOT_APPEARANCES:
        scene = make_scene(shader)
        robots = add_robots(scene, appearance, ((0.0, 0.0, 0.0), *BENCH_ROBOTS), spec)
        camera = tracker_camera(scene, robots[0], spec, CameraConfig())
        for _ in range(50):  # warm-up
            snap(scene, camera)
        setups[appearance] = (scene, camera)
    wall: dict[str, list[float]] = {a: [] for a in ROBOT_APPEARANCES}
    cpu: dict[str, list[float]] = {a: [] for a in ROBOT_APPEARANCES}
    for _ in range(repeats):
        for appearance, (scene, camera) in setups.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            for _ in range(frames):
                scene.update_render()
                camera.take_picture()
                camera.get_picture("Color")
            wall[appearance].append((time.perf_counter() - start) / frames * 1e3)
            cpu[appearance].append((time.process_time() - start_cpu) / frames * 1e3)
    return {a: {"wall": statistics.median(wall[a]), "cpu": statistics.median(cpu[a]),
                "wall_min": min(wall[a]), "cpu_min": min(cpu[a])} for a in ROBOT_APPEARANCES}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("artifacts/look"))
    parser.add_argument("--shader", default="minimal", choices=("minimal", "default"))
    parser.add_argument("--appearance", choices=ROBOT_APPEARANCES, action="append",
                        help="draw only these (repeatable); default: all")
    parser.add_argument("--bench", action="store_true", help="also time the tracker frame with five robots in view")
    parser.add_argument("--frames", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for appearance in args.appearance or ROBOT_APPEARANCES:
        for path in pictures(appearance, args.shader, args.out):
            print(path)
    if args.bench:
        cost = bench(args.shader, args.frames, args.repeats)
        print(f"ms per 64x64 tracker frame, 5 robots in view, {args.shader} shader, "
              f"{args.repeats} runs of {args.frames} frames (median / fastest run):")
        for appearance, ms in cost.items():
            print(f"{appearance:>9}: wall {ms['wall']:.3f} / {ms['wall_min']:.3f}, "
                  f"CPU {ms['cpu']:.3f} / {ms['cpu_min']:.3f}")
        ratio = {key: cost["epuck"][key] / cost["coloured"][key] for key in cost["epuck"]}
        print(f"epuck / coloured: wall {ratio['wall']:.2f} / {ratio['wall_min']:.2f}, "
              f"CPU {ratio['cpu']:.2f} / {ratio['cpu_min']:.2f}")


if __name__ == "__main__":
    main()

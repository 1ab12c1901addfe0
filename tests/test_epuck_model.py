"""The robots' appearances (pz_activetrack.sim.epuck_model), on SAPIEN's real renderer."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sapien
from PIL import Image
from sapien import render

from pz_activetrack.config import CameraConfig, EnvConfig, EpuckSpec
from pz_activetrack.rendering.mask_shader import read_rgba
from pz_activetrack.sim.epuck import TARGET_COLOR, TRACKER_COLOR, Epuck
from pz_activetrack.sim.epuck_model import ROBOT_APPEARANCES, body_color, detail_mesh
from pz_activetrack.sim.scene import TARGET, TRACKER
from pz_activetrack.sim.world import TrackingWorld

SPEC = EpuckSpec()
AWAY = (-2.0, 0.0, 0.0)  # behind the tracker's camera

# The visual shapes "coloured" has always built (recorded from the implementation before
# the appearances existed): type, local position, local rotation (w, x, y, z), size
# (radius and half length, or half sizes), material base colour.
_UP = [math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0]
_AXLE = [math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)]
_DARK = [0.08, 0.08, 0.08, 1.0]
COLOURED_SHAPES = [
    ("RenderShapeCylinder", [0.0, 0.0, 0.0235], _UP, [0.037, 0.0225], None),  # body, in the role colour
    ("RenderShapeCylinder", [0.0, 0.039, 0.0205], _AXLE, [0.0205, 0.0015], _DARK),
    ("RenderShapeCylinder", [0.0, -0.039, 0.0205], _AXLE, [0.0205, 0.0015], _DARK),
    ("RenderShapeBox", [0.01665, 0.0, 0.047], [1.0, 0.0, 0.0, 0.0], [0.01295, 0.004, 0.001], _DARK),  # heading bar
]


def f32(values) -> np.ndarray:
    return np.asarray(values, np.float32)


def shapes_of(robot: Epuck) -> list:
    return robot.entity.find_component_by_type(render.RenderBodyComponent).render_shapes


def size_of(shape) -> list[float]:
    if isinstance(shape, render.RenderShapeBox):
        return list(shape.half_size)
    return [shape.radius, shape.half_length]


def white_mask(image: np.ndarray) -> np.ndarray:
    """The "epuck" body: bright and bluish (the floor's light tiles are yellowish)."""
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return (r > 180) & (g > 180) & (b > 195) & (b - r >= 6)


def green_mask(image: np.ndarray) -> np.ndarray:
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return (g > 90) & (g > 1.6 * r) & (g > 1.3 * b)


def red_mask(image: np.ndarray) -> np.ndarray:
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return (r > 120) & (r > 2.5 * g) & (r > 2.5 * b)


@pytest.fixture()
def world(closing):
    """The env's world (floor, light, the tracker's camera) with its own target parked
    behind the tracker, out of view."""
    w = closing(TrackingWorld(EnvConfig()))
    w.reset(np.random.default_rng(0))
    w.robots[TRACKER].place(0.0, 0.0, 0.0)
    w.robots[TARGET].place(*AWAY)
    return w


def view_of(world, robot: Epuck, pose=(0.2, 0.0, -2.2)) -> np.ndarray:
    """The tracker's 64 x 64 image of ``robot`` at ``pose`` (0.2 m ahead by default)."""
    robot.place(*pose)
    image, _ = world.tracker_view()
    robot.place(*AWAY)
    return image


@pytest.mark.parametrize("heading_marker", [True, False])
def test_coloured_builds_the_shapes_it_always_built(heading_marker):
    scene = sapien.Scene()
    for color in (TRACKER_COLOR, TARGET_COLOR):
        robot = Epuck.build(scene, "robot", SPEC, color, heading_marker=heading_marker)
        expected = COLOURED_SHAPES if heading_marker else COLOURED_SHAPES[:3]
        shapes = shapes_of(robot)
        assert len(shapes) == len(expected)
        for shape, (kind, position, rotation, size, base_color) in zip(shapes, expected, strict=True):
            assert type(shape).__name__ == kind and shape.name == ""
            assert np.array_equal(shape.local_pose.p, f32(position))
            assert np.array_equal(shape.local_pose.q, f32(rotation))
            assert np.array_equal(f32(size_of(shape)), f32(size))
            material = shape.material
            assert np.array_equal(f32(material.base_color), f32(base_color or color))
            # SAPIEN's default material otherwise, as before
            assert list(material.emission) == [0.0, 0.0, 0.0, 0.0]
            assert (material.roughness, material.metallic, material.specular) == (1.0, 0.0, 0.0)
            assert material.base_color_texture is None
        assert set(robot.materials) == {"body", "wheel_left", "wheel_right"} | (
            {"heading_marker"} if heading_marker else set())
        assert list(robot.materials["body"].base_color) == list(shapes[0].material.base_color)


def test_epuck_is_two_shapes_the_same_for_every_role():
    scene = sapien.Scene()
    tracker = Epuck.build(scene, "tracker", SPEC, TRACKER_COLOR, appearance="epuck")
    target = Epuck.build(scene, "target", SPEC, TARGET_COLOR, appearance="epuck")
    for robot in (tracker, target):
        body, details = shapes_of(robot)
        assert (body.name, details.name) == ("body", "details")
        assert isinstance(body, render.RenderShapeCylinder) and isinstance(details, render.RenderShapeTriangleMesh)
        assert set(robot.materials) == {"body", "details"}
    assert list(tracker.materials["body"].base_color) == list(target.materials["body"].base_color)
    (tracker_part,), (target_part,) = shapes_of(tracker)[1].parts, shapes_of(target)[1].parts
    assert np.array_equal(tracker_part.vertices, target_part.vertices)
    assert np.array_equal(tracker_part.get_vertex_uv(), target_part.get_vertex_uv())


def test_the_epuck_seen_from_the_tracker_shows_body_pcb_and_leds(world, artifacts):
    robot = Epuck.build(world.scene, "look", SPEC, TARGET_COLOR, appearance="epuck")
    image = view_of(world, robot)
    Image.fromarray(np.kron(image, np.ones((6, 6, 1), np.uint8))).save(artifacts / "epuck_look_tracker_view.png")
    # at 0.2 m the robot is ~33 px wide: mostly pale shell, a green PCB band two rows
    # high along its top, and two or three LEDs of a few pixels each on that band
    white, green, red = (int(mask(image).sum()) for mask in (white_mask, green_mask, red_mask))
    assert white >= 250 and green >= 40 and red >= 5, (white, green, red)
    rows_green = np.nonzero(green_mask(image).any(axis=1))[0]
    rows_white = np.nonzero(white_mask(image).any(axis=1))[0]
    assert rows_green.max() <= rows_white.min() + 1  # the PCB is on top of the shell
    # nothing of it shows with the robot out of view
    empty, _ = world.tracker_view()
    assert not (white_mask(empty).any() or green_mask(empty).any() or red_mask(empty).any())


def test_epuck_tracker_and_target_look_alike_coloured_ones_do_not(world):
    views = {}
    for appearance in ROBOT_APPEARANCES:
        for role, color in (("tracker", TRACKER_COLOR), ("target", TARGET_COLOR)):
            robot = Epuck.build(world.scene, f"{appearance}_{role}", SPEC, color, appearance=appearance)
            robot.place(*AWAY)
            views[appearance, role] = view_of(world, robot)
    assert np.array_equal(views["epuck", "tracker"], views["epuck", "target"])
    assert np.abs(views["coloured", "tracker"].astype(int) - views["coloured", "target"]).max() > 100


def test_body_tint_recolours_the_body_in_place(world):
    robot = Epuck.build(world.scene, "look", SPEC, TARGET_COLOR, appearance="epuck")
    plain = view_of(world, robot)
    body = white_mask(plain)
    robot.set_body_tint((1.0, 0.5, 0.5))  # on the existing material: next update_render shows it
    tinted = view_of(world, robot)
    assert not white_mask(tinted).any()
    r, g, b = (tinted[body][:, i].astype(int) for i in range(3))
    assert (r - g).mean() > 40 and (r - b).mean() > 40  # the shell turned pink
    assert np.array_equal(green_mask(tinted), green_mask(plain))  # the PCB did not
    robot.set_body_tint((1.0, 1.0, 1.0))
    assert np.array_equal(view_of(world, robot), plain)
    # a tint given at build time is the same as one set later
    built_tinted = Epuck.build(world.scene, "tinted", SPEC, TARGET_COLOR, appearance="epuck", body_tint=(1.0, 0.5, 0.5))
    built_tinted.place(*AWAY)
    assert np.array_equal(view_of(world, built_tinted), tinted)


def test_the_robots_own_model_never_shows_in_its_camera(world):
    """The lens sits 7 mm in front of the camera, beyond its near plane: only back faces
    of it (culled) face the camera. The same view from a coloured and an e-puck tracker."""
    robot = Epuck.build(world.scene, "look", SPEC, TRACKER_COLOR, appearance="epuck")
    camera = world.camera
    own = world.scene.add_mounted_camera("own", robot.entity, sapien.Pose(list(SPEC.camera_position_m)),
                                         camera.width, camera.height, camera.fovy, camera.near, camera.far)
    robot.place(*AWAY)
    coloured, _ = world.tracker_view()
    world.robots[TRACKER].place(-2.0, 1.0, 0.0)
    robot.place(0.0, 0.0, 0.0)
    world.scene.update_render()
    own.take_picture()
    assert np.array_equal(read_rgba(own, world.picture_name)[..., :3], coloured)


@pytest.mark.fast
def test_no_face_of_the_details_looks_into_the_own_camera():
    vertices, triangles, normals, uvs = detail_mesh(SPEC, heading_marker=True)
    assert triangles.max() < len(vertices) and np.allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    camera = np.asarray(SPEC.camera_position_m)
    config = CameraConfig()
    tan_x = math.tan(config.fov_x_rad / 2)
    tan_y = tan_x * config.height_px / config.width_px
    corners = vertices[triangles]  # (n, 3, 3)
    face_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    front_facing = np.einsum("ij,ij->i", face_normals, camera - corners[:, 0]) > 0
    # points spread over each face (its corners alone can all lie outside the view of a
    # face that covers it), in barycentric steps of 1/6
    steps = [(i / 6, j / 6) for i in range(7) for j in range(7 - i)]
    weights = np.array([(1 - a - b, a, b) for a, b in steps])  # (m, 3)
    d = np.einsum("mk,nkj->nmj", weights, corners) - camera  # (n, m, 3)
    ahead = d[..., 0] > config.near_m
    in_view = ahead & (np.abs(d[..., 1]) < tan_x * d[..., 0]) & (np.abs(d[..., 2]) < tan_y * d[..., 0])
    assert not (front_facing & in_view.any(axis=1)).any()
    # the wheels' inner faces face the camera but lie behind it: the test can see faces
    assert front_facing.any()


@pytest.mark.parametrize("appearance", ["bogus", "Coloured"])
@pytest.mark.fast
def test_unknown_appearance_is_refused(appearance):
    with pytest.raises(ValueError, match="appearance"):
        body_color(appearance, TARGET_COLOR)


def test_collision_body_mass_and_motion_do_not_depend_on_the_look():
    runs = {}
    for appearance in ROBOT_APPEARANCES:
        scene = sapien.Scene()
        scene.set_timestep(0.016)
        robot = Epuck.build(scene, "robot", SPEC, TARGET_COLOR, appearance=appearance)
        body = robot.body
        (shape,) = body.collision_shapes
        facts = {"mass": body.mass, "inertia": tuple(body.inertia), "centre": tuple(body.cmass_local_pose.p),
                 "shape": type(shape).__name__, "position": tuple(shape.local_pose.p),
                 "rotation": tuple(shape.local_pose.q), "radius": shape.radius, "half_length": shape.half_length,
                 "density": shape.density, "locked": tuple(body.locked_motion_axes),
                 "no_gravity": body.disable_gravity}
        robot.place(0.0, 0.0, 0.3)
        robot.command(4.0, 6.0)
        poses = []
        for _ in range(50):
            robot.apply_drive(0.016)
            scene.step()
            poses.append(robot.pose2d())
        runs[appearance] = (facts, poses)
    assert runs["coloured"] == runs["epuck"]
    facts, _ = runs["epuck"]
    assert facts["shape"] == "PhysxCollisionShapeCylinder"
    assert (facts["radius"], facts["half_length"]) == pytest.approx((SPEC.body_radius_m, SPEC.body_height_m / 2))
    assert facts["position"][2] == pytest.approx(SPEC.ground_clearance_m + SPEC.body_height_m / 2)
    assert facts["mass"] == pytest.approx(SPEC.mass_kg, rel=0.01)
    _, poses = runs["epuck"]
    assert math.hypot(poses[-1][0], poses[-1][1]) > 0.05  # it did drive

"""The SAPIEN scene of one env: a walled, textured arena, the e-pucks, the trackers'
cameras and optional static obstacles, built, dressed and posed for each episode and
stepped (:class:`ArenaScene`); what the env reads from it is :mod:`pz_activetrack.sim.world`.

Split in the manner of ManiSkill3 tasks:

* :meth:`ArenaScene._load_scene` builds everything (about 3 ms), lazily, at the
  first :meth:`ArenaScene.reset`, so a world that was never reset is cheap and
  picklable; it is built anew for an episode whose obstacles change (a random
  :class:`~pz_activetrack.config.ObstacleField` draws a new layout every reset) or whose
  look is randomised (a new floor texture and light), with that episode's obstacles, floor
  and light from the start. Editing a scene that has rendered instead (taking out the old
  floor, obstacles or light) would leave every later frame's ``take_picture`` about three
  times as long on SAPIEN 3.0 (docs/performance.md, "Scene edits that slow every later
  frame"), which costs more than a new scene;
* :meth:`ArenaScene._initialize_episode` poses the robots for a new episode at
  start poses drawn from a seeded generator (re-posing is far cheaper than a rebuild;
  PhysX's pack/unpack is not exact, so resets go through poses only);
* :meth:`pz_activetrack.sim.world.TrackingWorld.evaluate` returns the geometry the task is
  judged on.

Coordinates: x, y on the floor, z up, metres; headings counter-clockwise from +x,
radians. The tracker's camera looks along the tracker's heading.
"""

from __future__ import annotations

import math

import numpy as np
import sapien
from sapien import render

from ..config import EnvConfig, ObstacleSpec
from ..randomization.appearance import EpisodeAppearance, draw_appearance
from ..rendering.mask_shader import MASK_PROPERTY, mask_shader_dir, picture_name
from ..rendering.renderer import COLOR_PICTURE, get_renderer, set_camera_shader
from .epuck import TARGET_COLOR, TRACKER_COLOR, Epuck
from .meshes import obstacles_mesh
from .obstacles import bounding_radius_m, sample_layout

TRACKER = "tracker_0"
TARGET = "target_0"
DISTRACTOR_PREFIX = "distractor_"
# Mask levels (the mask property, pz_activetrack.rendering.mask_shader, drawn as alpha = 255 *
# level / 16): target j has level 16 - j (target_0: alpha 255), distractors 1, the rest 0.
MASK_LEVELS = 16
MASK_DISTRACTOR = 1
TARGET_ALPHA_MIN, DISTRACTOR_ALPHA_MIN = 248, 8  # with one target: target_0 >= 248, distractors 8-247
TEAM_RING_M = 0.5  # with several targets, their start groups sit on a ring of this radius around the centre


def mask_level(target_index: int) -> int:
    return MASK_LEVELS - target_index


DISTRACTOR_CORRIDOR_M = 0.12  # at the start no distractor is this close to the tracker-target line

FLOOR_LIGHT = (200, 200, 190)
FLOOR_DARK = (125, 125, 120)
WALL_COLOR = (0.45, 0.35, 0.25, 1.0)
AMBIENT_RGB = (0.45, 0.45, 0.45)
LIGHT_DIRECTION = (0.3, 0.2, -1.0)
LIGHT_RGB = (0.75, 0.75, 0.75)
OBSTACLE_COLOR = (0.25, 0.35, 0.75, 1.0)
OVERVIEW_HEIGHT_M = 1.4  # top-down render camera height; fov 1 rad shows a 1.5 m square


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


class ArenaScene:
    """The SAPIEN scene of one environment instance: building, episodes, stepping
    (:class:`pz_activetrack.sim.world.TrackingWorld` adds what the env reads from it)."""

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        self.scene = None
        self.robots: dict[str, Epuck] = {}
        self.camera = None  # tracker_0's camera
        self.cameras: dict[str, object] = {}  # every tracker's camera
        self._target_seg_ids = np.zeros(0, np.int32)
        self._target_mask = False  # target pixels counted from the colour alpha (mask shader)
        self._shader = ""  # the camera shader (folder or SAPIEN name) of this scene, set with it
        self._picture = COLOR_PICTURE  # the picture a frame is read from (rendering.mask_shader.picture_name)
        self.appearance: EpisodeAppearance | None = None  # the randomised look of the episode, if any
        self._noise_rng: np.random.Generator | None = None
        self._pending_noise: dict[str, np.ndarray | None] = {}  # per camera: its next frame's noise, drawn ahead
        self._poses: dict[str, tuple[float, float, float]] = {}  # this step's readings (see pose)
        self._distractor_seg_ids = np.zeros(0, np.int32)
        self.obstacles: tuple[ObstacleSpec, ...] = ()  # the obstacles in the current scene
        self._obstacle_circles = np.zeros((3, 0))  # rows x, y, bounding radius (m); one column per obstacle

    # ------------------------------------------------------------------ building
    @property
    def tracker_names(self) -> tuple[str, ...]:
        return self.config.tracker_names

    @property
    def target_names(self) -> tuple[str, ...]:
        return self.config.target_names

    @property
    def distractor_names(self) -> tuple[str, ...]:
        return tuple(f"{DISTRACTOR_PREFIX}{i}" for i in range(self.config.world.distractors))

    @property
    def built(self) -> bool:
        return self.scene is not None

    def _load_scene(self, obstacles: tuple[ObstacleSpec, ...], episode_look: EpisodeAppearance | None = None) -> None:
        """Create the scene: light, floor, walls, obstacles, robots, camera; with
        ``episode_look`` (a randomised episode), its light and its floor (laid last)."""
        cfg = self.config
        get_renderer()  # raises NoRenderingDeviceError with the setup command
        mask_dir = mask_shader_dir(cfg.camera.shader) if cfg.camera.target_mask_in_alpha else None
        self._target_mask = mask_dir is not None
        # the shader of this scene's cameras, and the picture each frame is read from
        self._shader = str(mask_dir) if self._target_mask else cfg.camera.shader
        self._picture = picture_name(cfg.camera.shader) if self._target_mask else COLOR_PICTURE
        set_camera_shader(self._shader)
        scene = sapien.Scene()
        scene.set_timestep(cfg.world.physics_timestep_s)
        scene.set_ambient_light(list(AMBIENT_RGB))
        direction, rgb = ((LIGHT_DIRECTION, LIGHT_RGB) if episode_look is None
                          else (episode_look.light_direction, episode_look.light_rgb))
        self._light = scene.add_directional_light(list(direction), list(rgb))
        self.scene = scene
        if episode_look is None:
            self._add_floor()
        self._add_walls()
        self._add_obstacles(obstacles)
        look = cfg.world.robot_appearance
        self.robots = {}
        for name in self.tracker_names:
            self.robots[name] = Epuck.build(scene, name, cfg.epuck, TRACKER_COLOR, heading_marker=True, appearance=look)
        for name in self.target_names:
            self.robots[name] = Epuck.build(scene, name, cfg.epuck, TARGET_COLOR, heading_marker=True, appearance=look)
        for name in self.distractor_names:  # drawn like the target
            self.robots[name] = Epuck.build(scene, name, cfg.epuck, TARGET_COLOR, heading_marker=True,
                                            appearance=look)
        self._poses.clear()
        for robot in self.robots.values():
            robot.pose_cache = self._poses
        cam = cfg.camera
        self._fov_y = 2.0 * math.atan(math.tan(cam.fov_x_rad / 2.0) * cam.height_px / cam.width_px)
        self.cameras = {
            name: scene.add_mounted_camera(
                "tracker_camera" if name == TRACKER else f"{name}_camera", self.robots[name].entity,
                sapien.Pose(list(cfg.epuck.camera_position_m)), cam.width_px, cam.height_px, self._fov_y,
                cam.near_m, cam.far_m,
            )
            for name in self.tracker_names
        }
        self.camera = self.cameras[TRACKER]
        self._segmentation = (
            ("PositionSegmentation", 3) if cam.shader == "minimal" else ("Segmentation", 1)
        )
        self._target_seg_ids = np.array([self.robots[n].entity.per_scene_id for n in self.target_names], np.int32)
        self._distractor_seg_ids = np.array([self.robots[n].entity.per_scene_id for n in self.distractor_names],
                                            np.int32)
        if self._target_mask:  # the targets' and distractors' pixels get their alpha (module constants)
            levels = {id(self.robots[n].entity): mask_level(j) for j, n in enumerate(self.target_names)}
            levels.update({id(self.robots[n].entity): MASK_DISTRACTOR for n in self.distractor_names})
            for entity in scene.entities:
                body = entity.find_component_by_type(render.RenderBodyComponent)
                if body is not None:
                    body.set_property(MASK_PROPERTY, levels.get(id(entity), 0))
        if episode_look is not None:  # after the robots and cameras, where a floor laid into a built scene went
            self._add_floor(episode_look.floor_texture, episode_look.floor_texture_repeat_per_m)

    def _add_floor(self, texture: np.ndarray | None = None, repeats_per_m: float | None = None) -> None:
        """A textured quad, visual only (the robots never touch it, see
        :mod:`pz_activetrack.sim.epuck`): by default a checkerboard of ``floor_tile_m`` tiles,
        else ``texture`` (RGBA uint8) repeated ``repeats_per_m`` times per metre."""
        w = self.config.world
        if texture is None:
            texture = np.empty((2, 2, 4), np.uint8)
            texture[..., 3] = 255
            texture[0, 0, :3] = texture[1, 1, :3] = FLOOR_LIGHT
            texture[0, 1, :3] = texture[1, 0, :3] = FLOOR_DARK
            repeats_per_m = 1.0 / (2 * w.floor_tile_m)  # the checker texture holds 2 x 2 tiles
            filter_mode = "nearest"
        else:
            filter_mode = "linear"
        material = render.RenderMaterial(base_color=[1.0, 1.0, 1.0, 1.0])
        material.base_color_texture = render.RenderTexture2D(
            np.ascontiguousarray(texture), "R8G8B8A8Unorm", filter_mode=filter_mode
        )
        h = w.arena_size_m / 2
        repeats = w.arena_size_m * repeats_per_m
        vertices = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], np.float32)
        uvs = np.array([[0, 0], [repeats, 0], [repeats, repeats], [0, repeats]], np.float32)
        normals = np.tile(np.array([0, 0, 1], np.float32), (4, 1))
        triangles = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
        body = render.RenderBodyComponent()
        body.attach(render.RenderShapeTriangleMesh(vertices, triangles, normals, uvs, material))
        floor = sapien.Entity()
        floor.name = "floor"
        floor.add_component(body)
        self.scene.add_entity(floor)
        if self._target_mask and self.robots:  # laid after _load_scene gave every body its mask level
            body.set_property(MASK_PROPERTY, 0)
        self._floor = floor

    def _add_walls(self) -> None:
        w = self.config.world
        h, t, z = w.arena_size_m / 2, w.wall_thickness_m, w.wall_height_m / 2
        material = render.RenderMaterial(base_color=list(WALL_COLOR))
        self._wall_material = material
        for i, (cx, cy, sx, sy) in enumerate(
            [(h + t / 2, 0, t / 2, h + t), (-h - t / 2, 0, t / 2, h + t),
             (0, h + t / 2, h + t, t / 2), (0, -h - t / 2, h + t, t / 2)]
        ):
            builder = self.scene.create_actor_builder()
            builder.add_box_collision(half_size=[sx, sy, z])
            builder.add_box_visual(half_size=[sx, sy, z], material=material)
            builder.set_initial_pose(sapien.Pose([cx, cy, z]))
            builder.build_static(name=f"wall_{i}")

    def _add_obstacles(self, obstacles: tuple[ObstacleSpec, ...]) -> None:
        """Add ``obstacles`` to the scene (collision shapes, and visuals: one merged mesh or
        one per obstacle) and make them the world's obstacles."""
        self.obstacles = obstacles
        self._obstacle_circles = np.array(
            [(o.position_m[0], o.position_m[1], bounding_radius_m(o)) for o in obstacles], np.float64,
        ).reshape(-1, 3).T
        merged = self.config.world.merge_obstacle_visuals and obstacles
        for obstacle in obstacles:
            self._add_obstacle(obstacle, visual=not merged)
        if merged:
            self._add_obstacles_visual(obstacles)

    def _add_obstacle(self, spec: ObstacleSpec, visual: bool = True) -> None:
        """A static obstacle: its collision shape, and its visual unless all obstacles
        are drawn as one mesh (:meth:`_add_obstacles_visual`)."""
        builder = self.scene.create_actor_builder()
        material = render.RenderMaterial(base_color=list(OBSTACLE_COLOR))
        sx, sy, sz = spec.size_m
        if spec.shape == "box":
            half = [sx / 2, sy / 2, sz / 2]
            builder.add_box_collision(half_size=half)
            if visual:
                builder.add_box_visual(half_size=half, material=material)
        else:
            upright = sapien.Pose([0, 0, 0], [math.sqrt(0.5), 0, -math.sqrt(0.5), 0])
            builder.add_cylinder_collision(upright, radius=sx / 2, half_length=sz / 2)
            if visual:
                builder.add_cylinder_visual(upright, radius=sx / 2, half_length=sz / 2, material=material)
        x, y = spec.position_m
        builder.set_initial_pose(
            sapien.Pose([x, y, sz / 2], [math.cos(spec.yaw_rad / 2), 0, 0, math.sin(spec.yaw_rad / 2)])
        )
        builder.build_static(name="obstacle")

    def _add_obstacles_visual(self, obstacles: tuple[ObstacleSpec, ...]) -> None:
        """Every obstacle's visual as one shape (pz_activetrack.sim.meshes): one draw per frame."""
        material = render.RenderMaterial(base_color=list(OBSTACLE_COLOR))
        body = render.RenderBodyComponent()
        body.attach(render.RenderShapeTriangleMesh(*obstacles_mesh(obstacles), material))
        entity = sapien.Entity()
        entity.name = "obstacles_visual"
        entity.add_component(body)
        self.scene.add_entity(entity)

    # ------------------------------------------------------------------ episodes
    def reset(self, rng: np.random.Generator) -> None:
        """Draw the episode's start poses (and obstacle layout, and randomised look), build
        the scene if it is missing or they change it (module docstring), and pose the robots."""
        self._pending_noise.clear()  # drawn for a frame of the episode before, never read
        poses = self._draw_start_poses(rng)
        obstacles = self.config.world.obstacles
        field = self.config.world.obstacle_field
        if field is not None:
            keep_clear = [(x, y) for x, y, _ in poses.values()]
            obstacles = obstacles + sample_layout(field, rng, keep_clear)
        randomization = self.config.world.randomization
        look = None
        if randomization.enabled:  # drawn last: the poses and layouts of other setups stay as they were
            seed = int(rng.integers(2**63))
            self._noise_rng = np.random.default_rng([seed, 1])
            robots = len(self.tracker_names) + len(self.target_names) + len(self.distractor_names)
            look = draw_appearance(randomization, np.random.default_rng([seed, 0]), robots)
        if not self.built or look is not None or obstacles != self.obstacles:
            self.close()
            self._load_scene(obstacles, look)
        self._initialize_episode(poses)
        if look is not None:
            self._apply_appearance(look)

    def _apply_appearance(self, look: EpisodeAppearance) -> None:
        """Dress the scene built for one randomised episode (pz_activetrack.randomization)
        in what :meth:`_load_scene` did not: walls, ambient light, body tints, camera."""
        self.appearance = look
        self._wall_material.base_color = list(look.wall_rgba)
        self.scene.set_ambient_light(list(look.ambient_rgb))
        for robot, tint in zip(self.robots.values(), look.body_tints, strict=True):
            robot.set_body_tint(tint)
        yaw, pitch = look.camera_yaw_pitch_rad
        position = np.add(self.config.epuck.camera_position_m, look.camera_offset_m)
        for camera in self.cameras.values():
            camera.set_local_pose(sapien.Pose(position.tolist(), _yaw_pitch_quaternion(yaw, pitch)))
            camera.set_fovy(self._fov_y * look.fov_scale, compute_x=True)

    def _initialize_episode(self, poses: dict[str, tuple[float, float, float]]) -> None:
        """Place both robots at rest at their start poses."""
        for name, (x, y, yaw) in poses.items():
            self.robots[name].place(x, y, yaw)

    def _draw_start_poses(self, rng: np.random.Generator) -> dict[str, tuple[float, float, float]]:
        """Tracker near the arena centre facing a random direction; the target ahead of
        it at about the start distance, slightly off the optical axis, any heading (with
        teams: :meth:`_draw_team_poses`)."""
        if self.config.n_trackers > 1 or self.config.n_targets > 1:
            poses = self._draw_team_poses(rng)
            for name in self.distractor_names:
                poses[name] = self._draw_distractor_pose(rng, poses)
            return poses
        w = self.config.world
        tx, ty = rng.uniform(-w.start_position_jitter_m, w.start_position_jitter_m, size=2)
        tyaw = rng.uniform(-math.pi, math.pi)
        distance = w.start_distance_m + rng.uniform(-w.start_distance_jitter_m, w.start_distance_jitter_m)
        bearing = rng.uniform(-w.start_bearing_jitter_rad, w.start_bearing_jitter_rad)
        gyaw = tyaw + rng.uniform(-w.start_heading_jitter_rad, w.start_heading_jitter_rad)
        cx, cy = self.camera_xy(tx, ty, tyaw)
        # place the target on the ray from the camera, at `distance` from the tracker centre
        gx, gy = _point_on_ray_at_distance((tx, ty), (cx, cy), tyaw + bearing, distance)
        poses = {
            TRACKER: (float(tx), float(ty), float(tyaw)),
            TARGET: (float(gx), float(gy), float(wrap_angle(gyaw))),
        }
        for name in self.distractor_names:  # no draws at all without distractors
            poses[name] = self._draw_distractor_pose(rng, poses)
        return poses

    def _draw_team_poses(self, rng: np.random.Generator) -> dict[str, tuple[float, float, float]]:
        """Teams: target j at a group centre (the arena centre with one target, else on a
        ring of TEAM_RING_M around it, evenly spaced, jittered), any heading; the trackers
        assigned to target j (i mod n_targets == j) around it at the start distance, evenly
        spaced in angle, each facing it (within the bearing jitter): no two robots overlap."""
        cfg, w = self.config, self.config.world
        poses: dict[str, tuple[float, float, float]] = {}
        m = cfg.n_targets
        offset = rng.uniform(-math.pi, math.pi)
        for j, name in enumerate(self.target_names):
            angle = offset + 2 * math.pi * j / m
            ring = TEAM_RING_M if m > 1 else 0.0
            jx, jy = rng.uniform(-w.start_position_jitter_m, w.start_position_jitter_m, size=2)
            poses[name] = (float(ring * math.cos(angle) + jx), float(ring * math.sin(angle) + jy),
                           float(rng.uniform(-math.pi, math.pi)))
        for j, target in enumerate(self.target_names):
            followers = [name for i, name in enumerate(self.tracker_names) if cfg.assigned_target(i) == j]
            gx, gy, _ = poses[target]
            around = rng.uniform(-math.pi, math.pi)
            for k, name in enumerate(followers):
                direction = around + 2 * math.pi * k / len(followers)  # from the target to the tracker
                distance = w.start_distance_m + rng.uniform(-w.start_distance_jitter_m, w.start_distance_jitter_m)
                yaw = wrap_angle(direction + math.pi + rng.uniform(-w.start_bearing_jitter_rad,
                                                                   w.start_bearing_jitter_rad))
                poses[name] = (float(gx + distance * math.cos(direction)), float(gy + distance * math.sin(direction)),
                               float(yaw))
        return {name: poses[name] for name in (*self.tracker_names, *self.target_names)}

    def _draw_distractor_pose(self, rng: np.random.Generator,
                              taken: dict[str, tuple[float, float, float]]) -> tuple[float, float, float]:
        """A distractor start pose in the ring around the target, clear of the robots
        already placed and of the tracker-target line (the target starts in view)."""
        (tx, ty, _), (gx, gy, _) = taken[TRACKER], taken[TARGET]
        low, high = self.config.world.distractor_start_ring_m
        clearance = 2 * self.config.epuck.body_radius_m + 0.03
        for _ in range(1000):
            angle, radius = rng.uniform(-math.pi, math.pi), rng.uniform(low, high)
            x, y = gx + radius * math.cos(angle), gy + radius * math.sin(angle)
            if (all(math.hypot(x - px, y - py) >= clearance for px, py, _ in taken.values())
                    and _distance_to_segment((x, y), (tx, ty), (gx, gy)) >= DISTRACTOR_CORRIDOR_M):
                return float(x), float(y), float(rng.uniform(-math.pi, math.pi))
        raise RuntimeError("no room for a distractor start pose; widen WorldConfig.distractor_start_ring_m")

    # ------------------------------------------------------------------ stepping
    def step(self, wheel_speeds_rad_s: dict[str, tuple[float, float]]) -> None:
        """Advance one control period with the given wheel speeds (rad/s) per robot."""
        for name, (left, right) in wheel_speeds_rad_s.items():
            self.robots[name].command(left, right)
        dt = self.config.world.physics_timestep_s
        robots = tuple(self.robots.values())
        for _ in range(self.config.world.physics_substeps):
            for robot in robots:
                robot.apply_drive(dt)
            self.scene.step()
        self._poses.clear()

    def pose(self, name: str) -> tuple[float, float, float]:
        """A robot's planar pose (x m, y m, yaw rad), read from the simulator once per step
        (the observations, rewards and infos of a step all use the same reading; a
        physics step or placing a robot clears the readings)."""
        pose = self._poses.get(name)
        if pose is None:
            pose = self._poses[name] = self.robots[name].pose2d()
        return pose

    def camera_xy(self, x: float, y: float, yaw: float) -> tuple[float, float]:
        """Planar position (m) of the camera of a robot at pose (x, y, yaw)."""
        cx, cy, _ = self.config.epuck.camera_position_m
        return (x + cx * math.cos(yaw) - cy * math.sin(yaw), y + cx * math.sin(yaw) + cy * math.cos(yaw))

    def close(self) -> None:
        """Drop the scene (the shared renderer stays alive for the next one)."""
        self.camera = None
        self.cameras = {}
        self.robots = {}
        self.scene = None
        self.obstacles = ()


def _yaw_pitch_quaternion(yaw: float, pitch: float) -> list[float]:
    """SAPIEN quaternion (w, x, y, z) of a yaw about z, then a pitch about the new y (+ = down)."""
    cy, sy, cp, sp = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(pitch / 2), math.sin(pitch / 2)
    return [cy * cp, -sy * sp, cy * sp, sy * cp]


def _distance_to_segment(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    """Distance (m) from point ``p`` to the segment ``a``-``b`` in the plane."""
    ax, ay, bx, by = *a, *b
    dx, dy = bx - ax, by - ay
    t = max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / (dx * dx + dy * dy)))
    return math.hypot(p[0] - (ax + t * dx), p[1] - (ay + t * dy))


def _point_on_ray_at_distance(
    centre: tuple[float, float], origin: tuple[float, float], direction_rad: float, distance: float
) -> tuple[float, float]:
    """Point on the ray from ``origin`` along ``direction_rad`` whose distance to
    ``centre`` is ``distance`` (the origin lies within ``distance`` of the centre)."""
    ux, uy = math.cos(direction_rad), math.sin(direction_rad)
    ox, oy = origin[0] - centre[0], origin[1] - centre[1]
    b = ox * ux + oy * uy
    c = ox * ox + oy * oy - distance * distance
    t = -b + math.sqrt(b * b - c)
    return origin[0] + t * ux, origin[1] + t * uy

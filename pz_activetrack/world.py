"""The physical world: a SAPIEN scene with a walled, textured arena, two e-pucks, the
tracker's camera and optional static obstacles.

Split in the manner of ManiSkill3 tasks:

* :meth:`TrackingWorld._load_scene` builds everything (about 3 ms), lazily, at the
  first :meth:`TrackingWorld.reset`, so a world that was never reset is cheap and
  picklable; it is built anew for an episode whose obstacles change (a random
  :class:`~pz_activetrack.config.ObstacleField` draws a new layout every reset) or whose
  look is randomised (a new floor texture and light), with that episode's obstacles, floor
  and light from the start. Editing a scene that has rendered instead (taking out the old
  floor, obstacles or light) would leave every later frame's ``take_picture`` about three
  times as long on SAPIEN 3.0 (docs/performance.md, "Scene edits that slow every later
  frame"), which costs more than a new scene;
* :meth:`TrackingWorld._initialize_episode` poses the robots for a new episode at
  start poses drawn from a seeded generator (re-posing is far cheaper than a rebuild;
  PhysX's pack/unpack is not exact, so resets go through poses only);
* :meth:`TrackingWorld.evaluate` returns the geometry the task is judged on.

Coordinates: x, y on the floor, z up, metres; headings counter-clockwise from +x,
radians. The tracker's camera looks along the tracker's heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import sapien
from sapien import render

from . import awake
from .config import EnvConfig, ObstacleSpec
from .epuck import TARGET_COLOR, TRACKER_COLOR, Epuck
from .mask_shader import MASK_PROPERTY, mask_shader_dir, picture_name, read_rgba
from .meshes import obstacles_mesh
from .obstacles import bounding_radius_m, sample_layout
from .randomization import EpisodeAppearance, camera_noise, degrade, draw_appearance
from .rendering import COLOR_PICTURE, follow_render_threads, get_renderer, set_camera_shader

TRACKER = "tracker_0"
TARGET = "target_0"
DISTRACTOR_PREFIX = "distractor_"
# Mask levels (the mask property, pz_activetrack.mask_shader, drawn as alpha = 255 *
# level / 16): target j has level 16 - j (target_0: alpha 255), distractors 1, the rest 0.
MASK_LEVELS = 16
MASK_DISTRACTOR = 1
TARGET_ALPHA_MIN, DISTRACTOR_ALPHA_MIN = 248, 8  # with one target: target_0 >= 248, distractors 8-247
TEAM_RING_M = 0.5  # with several targets, their start groups sit on a ring of this radius around the centre


def mask_level(target_index: int) -> int:
    return MASK_LEVELS - target_index


@dataclass(frozen=True)
class View:
    """What one tracker's camera saw in a step."""

    image: np.ndarray  # RGB uint8, height x width x 3
    target_pixels: tuple[int, ...]  # visible pixels of each target, by target index
    distractor_pixels: int
    mask: np.ndarray  # the mask (alpha or segmentation ids) the counts come from
DISTRACTOR_CORRIDOR_M = 0.12  # at the start no distractor is this close to the tracker-target line

FLOOR_LIGHT = (200, 200, 190)
FLOOR_DARK = (125, 125, 120)
WALL_COLOR = (0.45, 0.35, 0.25, 1.0)
AMBIENT_RGB = (0.45, 0.45, 0.45)
LIGHT_DIRECTION = (0.3, 0.2, -1.0)
LIGHT_RGB = (0.75, 0.75, 0.75)
OBSTACLE_COLOR = (0.25, 0.35, 0.75, 1.0)
OVERVIEW_HEIGHT_M = 1.4  # top-down render camera height; fov 1 rad shows a 1.5 m square


IR_CLEARANCE_MARGIN_M = 0.01  # slack on the IR pre-check (bodies move < 5 mm per sub-step)


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class Geometry:
    """Relative geometry of the two robots at one instant (planar, SI units)."""

    distance_m: float  # centre-to-centre distance between the robots
    bearing_rad: float  # direction camera -> target centre, relative to the optical axis; + = left
    target_in_tracker: tuple[float, float]  # target centre in the tracker frame (x fwd, y left)
    tracker_in_target: tuple[float, float]  # tracker centre in the target frame
    relative_heading_rad: float  # tracker heading minus target heading, wrapped


class TrackingWorld:
    """The SAPIEN scene of one environment instance."""

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        self.scene = None
        self.robots: dict[str, Epuck] = {}
        self.camera = None  # tracker_0's camera
        self.cameras: dict[str, object] = {}  # every tracker's camera
        self._overview = None
        self._target_seg_ids = np.zeros(0, np.int32)
        self._target_mask = False  # target pixels counted from the colour alpha (mask shader)
        self._shader = ""  # the camera shader (folder or SAPIEN name) of this scene, set with it
        self._picture = COLOR_PICTURE  # the picture a frame is read from (pz_activetrack.mask_shader.picture_name)
        self._views: dict[str, View] = {}  # each tracker's last frame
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
        :mod:`pz_activetrack.epuck`): by default a checkerboard of ``floor_tile_m`` tiles,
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
        """Every obstacle's visual as one shape (pz_activetrack.meshes): one draw per frame."""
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

    # ------------------------------------------------------------------ sensing
    def request_view(self) -> None:
        """Start rendering every tracker's camera for the current poses. The renderer works
        while Python goes on; :meth:`read_view` / :meth:`read_views` wait for the frames.
        The env computes geometry, rewards, the targets' sensing and the sight lines in
        between, and this method draws the frames' pixel noise (randomised levels) before it
        returns, so that all of it runs while the renderer's thread draws."""
        follow_render_threads()
        awake.touch()
        self.scene.update_render()
        for camera in self.cameras.values():
            camera.take_picture()
        if self.appearance is not None:
            # the frames' pixel noise (None for an episode without), drawn while they render: the
            # same draws, in camera order, that reading them would make; a second request before
            # a read keeps the first's
            shape = (self.config.camera.height_px, self.config.camera.width_px, 3)
            for name in self.cameras:
                if name not in self._pending_noise:
                    self._pending_noise[name] = camera_noise(self.appearance, shape, self._noise_rng)

    def read_views(self) -> dict[str, View]:
        """Every tracker's frame requested last, with its target and distractor pixel counts."""
        self._views = {tracker: self._read(tracker, camera) for tracker, camera in self.cameras.items()}
        return self._views

    def read_view(self) -> tuple[np.ndarray, int]:
        """tracker_0's frame requested last: (RGB uint8 H x W x 3, visible pixels of target_0).
        With several trackers use :meth:`read_views`, which reads every camera."""
        view = self.read_views()[TRACKER]
        return view.image, view.target_pixels[0]

    def _read(self, tracker: str, camera) -> View:
        picture = read_rgba(camera, self._picture)
        noise = self._pending_noise.pop(tracker, None)
        n_targets = len(self._target_seg_ids)
        if self._target_mask:  # one readback: the masks are in the alpha channel
            alpha = picture[..., 3]
            if n_targets == 1:
                target = int(np.count_nonzero(alpha >= TARGET_ALPHA_MIN))
                distractors = (int(np.count_nonzero(alpha >= DISTRACTOR_ALPHA_MIN)) - target
                               if self._distractor_seg_ids.size else 0)
                return View(self._camera_image(picture, noise), (target,), distractors, alpha)
            levels = (alpha.astype(np.uint16) * MASK_LEVELS + 127) // 255
            counts = np.bincount(levels.ravel(), minlength=MASK_LEVELS + 1)
            return View(self._camera_image(picture, noise), tuple(int(counts[mask_level(j)]) for j in range(n_targets)),
                        int(counts[MASK_DISTRACTOR]), levels)
        image = self._camera_image(picture, noise)
        name, channel = self._segmentation
        seg = camera.get_picture(name)[..., channel]
        targets = tuple(int(np.count_nonzero(seg == i)) for i in self._target_seg_ids)
        distractors = (int(np.count_nonzero(np.isin(seg, self._distractor_seg_ids)))
                       if self._distractor_seg_ids.size else 0)
        return View(image, targets, distractors, seg)

    def _target_mask_of(self, tracker: str, target_index: int) -> np.ndarray | None:
        view = self._views.get(tracker)
        if view is None:
            return None
        if not self._target_mask:
            return view.mask == self._target_seg_ids[target_index]
        if len(self._target_seg_ids) == 1:
            return view.mask >= TARGET_ALPHA_MIN
        return view.mask == mask_level(target_index)

    def tracker_view(self) -> tuple[np.ndarray, int]:
        """Render the tracker camera now: (RGB uint8 image H x W x 3, visible target pixels)."""
        self.request_view()
        return self.read_view()

    def _camera_image(self, picture: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
        """RGB of the tracker's picture, through the randomised camera model if any (``noise``:
        its pixel noise drawn ahead by :meth:`request_view`, or None to draw it now)."""
        image = _rgb_uint8(picture)
        if self.appearance is not None and self.appearance.degrades:
            image = degrade(image, self.appearance, self._noise_rng, noise)
        return image

    @property
    def camera_shader(self) -> str:
        """The shader this scene's cameras were made with: a SAPIEN shader's name, or the
        folder of the target-mask shader derived from it (:mod:`pz_activetrack.mask_shader`)."""
        return self._shader

    @property
    def picture_name(self) -> str:
        """The picture a tracker camera's frame is read from: RGB and target mask in one
        (:func:`pz_activetrack.mask_shader.read_rgba` reads it as ``(H, W, 4)`` uint8)."""
        return self._picture

    @property
    def distractor_pixels(self) -> int:
        """Pixels of distractors in tracker_0's frame read last (0 without distractors)."""
        view = self._views.get(TRACKER)
        return view.distractor_pixels if view is not None else 0

    def target_bbox_px(self, tracker: str = TRACKER, target_index: int = 0) -> tuple[int, int, int, int] | None:
        """Ground-truth box ``(x, y, width, height)`` in pixels of a target's visible
        pixels in a tracker's frame read last (image x to the right, y down), or None when
        none is visible. Computed on demand from the mask, not every step."""
        mask = self._target_mask_of(tracker, target_index)
        if mask is None:
            return None
        ys, xs = np.nonzero(mask)
        if xs.size == 0:
            return None
        return int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)

    def camera_xy(self, x: float, y: float, yaw: float) -> tuple[float, float]:
        """Planar position (m) of the camera of a robot at pose (x, y, yaw)."""
        cx, cy, _ = self.config.epuck.camera_position_m
        return (x + cx * math.cos(yaw) - cy * math.sin(yaw), y + cx * math.sin(yaw) + cy * math.cos(yaw))

    def evaluate(self, tracker: str = TRACKER, target: str = TARGET) -> Geometry:
        """Relative geometry of a tracker and a target, from the simulator's true poses."""
        tx, ty, tyaw = self.pose(tracker)
        gx, gy, gyaw = self.pose(target)
        cx, cy = self.camera_xy(tx, ty, tyaw)
        dx, dy = gx - tx, gy - ty
        c, s = math.cos(tyaw), math.sin(tyaw)
        cg, sg = math.cos(gyaw), math.sin(gyaw)
        return Geometry(
            distance_m=math.hypot(dx, dy),
            bearing_rad=wrap_angle(math.atan2(gy - cy, gx - cx) - tyaw),
            target_in_tracker=(c * dx + s * dy, -s * dx + c * dy),
            tracker_in_target=(-(cg * dx + sg * dy), -(-sg * dx + cg * dy)),
            relative_heading_rad=wrap_angle(tyaw - gyaw),
        )

    def ir_readings(self, name: str) -> np.ndarray:
        """The robot's 8 IR proximity readings in [0, 1]: 1 - distance / range to the
        nearest surface along each sensor ray (0 = nothing within ``ir_range_m``)."""
        spec = self.config.epuck
        x, y, yaw = self.pose(name)
        readings = np.zeros(len(spec.ir_sensor_angles_rad), np.float32)
        start = spec.body_radius_m + 1e-4
        if self._nothing_within(name, x, y, start + spec.ir_range_m + IR_CLEARANCE_MARGIN_M):
            return readings  # no collider in reach: every ray would miss (saves 8 raycasts)
        system = self.scene.physx_system
        for i, angle in enumerate(spec.ir_sensor_angles_rad):
            d = np.array([math.cos(yaw + angle), math.sin(yaw + angle), 0.0], np.float32)
            origin = np.array([x + start * d[0], y + start * d[1], spec.ir_height_m], np.float32)
            hit = system.raycast(origin, d, spec.ir_range_m)
            if hit is not None:
                readings[i] = max(0.0, 1.0 - hit.distance / spec.ir_range_m)
        return readings

    def scan(self, name: str, rays: int, range_m: float) -> np.ndarray:
        """A ring of ``rays`` rays from the robot's rim at the IR sensors' height, the first
        along its heading, then counter-clockwise: ``(proximity, robot)`` per ray, flattened,
        with ``proximity = 1 - distance / range_m`` to the first surface (0: none within
        ``range_m``) and ``robot`` 1 where that surface belongs to another robot
        (:class:`pz_activetrack.config.TargetObservationConfig`)."""
        spec = self.config.epuck
        x, y, yaw = self.pose(name)
        out = np.zeros(2 * rays, np.float32)
        start = spec.body_radius_m + 1e-4
        system = self.scene.physx_system
        for i in range(rays):
            angle = yaw + 2.0 * math.pi * i / rays
            d = np.array([math.cos(angle), math.sin(angle), 0.0], np.float32)
            origin = np.array([x + start * d[0], y + start * d[1], spec.ir_height_m], np.float32)
            hit = system.raycast(origin, d, range_m)
            if hit is not None:
                out[2 * i] = max(0.0, 1.0 - hit.distance / range_m)
                out[2 * i + 1] = float(hit.component.entity.name in self.robots)
        return out

    def _nothing_within(self, name: str, x: float, y: float, reach_m: float) -> bool:
        """True when no collider (wall, other robot, obstacle) can come within ``reach_m``
        of the point (x, y): a conservative test on bounding circles. Only a shortcut (the
        rays are cast whenever it says False), so rounding at its threshold changes no reading."""
        inner = self.config.world.arena_size_m / 2 - reach_m  # walls' inner faces at +-arena/2
        if abs(x) > inner or abs(y) > inner:
            return False
        radius = self.config.epuck.body_radius_m
        for other in self.robots:
            if other != name:
                ox, oy, _ = self.pose(other)
                if math.hypot(ox - x, oy - y) < reach_m + radius:
                    return False
        ox, oy, r = self._obstacle_circles  # one vector test: crowded levels have ~30 obstacles
        return bool(np.all(np.hypot(ox - x, oy - y) >= reach_m + r))

    def touching(self, name_a: str, name_b: str, tolerance_m: float = 1e-3) -> bool:
        """True when PhysX reports a contact closer than ``tolerance_m`` between an
        entity named ``name_a`` and one named ``name_b`` (e.g. "target_0", "obstacle")."""
        for contact in self.scene.get_contacts():
            if {body.entity.name for body in contact.bodies} == {name_a, name_b} and any(
                point.separation < tolerance_m for point in contact.points
            ):
                return True
        return False

    # ------------------------------------------------------------------ overview
    def render_overview(self, size_px: int) -> np.ndarray:
        """Top-down frame following the robots, with the tracker's view inset (uint8 RGB)."""
        if self._overview is None:
            set_camera_shader(self._shader)  # another scene may have chosen another one since
            self._overview = self.scene.add_camera("overview", size_px, size_px, 1.0, 0.05, 10.0)
        agents = [self.robots[name].pose2d() for name in (*self.tracker_names, *self.target_names)]
        cx, cy = sum(p[0] for p in agents) / len(agents), sum(p[1] for p in agents) / len(agents)
        # looking straight down; image up = world +x
        self._overview.entity.set_pose(
            sapien.Pose([cx, cy, OVERVIEW_HEIGHT_M], [math.sqrt(0.5), 0, math.sqrt(0.5), 0])
        )
        self.scene.update_render()
        self._overview.take_picture()
        frame = _rgb_uint8(read_rgba(self._overview, self._picture))
        self.camera.take_picture()
        view = _rgb_uint8(read_rgba(self.camera, self._picture))
        scale = max(1, size_px // (3 * view.shape[1]))
        inset = np.repeat(np.repeat(view, scale, axis=0), scale, axis=1)
        h, w = inset.shape[:2]
        frame[: h + 4, : w + 4] = 255
        frame[2 : h + 2, 2 : w + 2] = inset
        return frame

    def close(self) -> None:
        """Drop the scene (the shared renderer stays alive for the next one)."""
        self.camera = None
        self.cameras = {}
        self._views = {}
        self._overview = None
        self.robots = {}
        self.scene = None
        self.obstacles = ()


def _rgb_uint8(picture: np.ndarray) -> np.ndarray:
    """RGB uint8 from a colour picture (uint8 as set by :mod:`.rendering` or read by
    :func:`.mask_shader.read_rgba`, or float)."""
    if picture.dtype == np.uint8:
        if picture.ndim == 3 and picture.shape[2] == 4 and picture.flags.c_contiguous:
            # the same bytes as copying picture[..., :3], in ~1.5 us against ~20 us a 64 x 64 frame
            return cv2.cvtColor(picture, cv2.COLOR_RGBA2RGB)
        return np.ascontiguousarray(picture[..., :3])
    return (np.clip(picture[..., :3], 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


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

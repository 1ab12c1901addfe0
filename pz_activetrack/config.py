"""Typed configuration for the world and the environment.

Every default that comes from the paper ("Temporal Difference Rewards for End-to-end
Vision-based Active Robot Tracking using Deep Reinforcement Learning", see
``shared/paper``) is marked ``[paper]``; defaults taken from the e-puck's Webots model
(``E-puck.proto`` and the Webots e-puck guide) are marked ``[e-puck]``; everything else
is our choice and says why.

Three nested dataclasses describe the physical world (:class:`EpuckSpec`,
:class:`CameraConfig`, :class:`WorldConfig`) and one the task (:class:`EnvConfig`).
All are frozen; build a variant with :func:`dataclasses.replace` or with
:meth:`EnvConfig.from_kwargs`, which accepts nested dicts::

    EnvConfig.from_kwargs(action_type="continuous", camera={"shader": "default"})
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from .exceptions import ConfigError, UnknownOptionError
from .randomization.appearance import RandomizationConfig

ActionType = Literal["discrete", "continuous"]
RewardType = Literal["negative", "hint", "td"]
Shader = Literal["minimal", "default"]
ObstacleShape = Literal["box", "cylinder"]

ACTION_TYPES: tuple[str, ...] = ("discrete", "continuous")
REWARD_TYPES: tuple[str, ...] = ("negative", "hint", "td")
SHADERS: tuple[str, ...] = ("minimal", "default")
ROBOT_APPEARANCES: tuple[str, ...] = ("coloured", "epuck")
MAX_DISTRACTORS = 16  # start poses are drawn without overlap in a ring around the target
RobotAppearance = Literal["coloured", "epuck"]
RENDER_MODES: tuple[str, ...] = ("rgb_array", "human")
IMAGE_DTYPES: tuple[str, ...] = ("uint8", "float32")
ASSIGNMENTS: tuple[str, ...] = ("fixed", "coverage")
MAX_SCAN_RAYS = 64  # rays of a target's scan (TargetObservationConfig)
MAX_TEAM_SIZE = 8  # trackers or targets; one camera per tracker, a mask level per target
IMAGE_LAYOUTS: tuple[str, ...] = ("hwc", "chw")


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def _positive(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        _require(
            isinstance(value, (int, float)) and math.isfinite(value) and value > 0,
            f"{type(obj).__name__}.{name} must be a positive finite number, got {value!r}",
        )


def _non_negative(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        _require(
            isinstance(value, (int, float)) and math.isfinite(value) and value >= 0,
            f"{type(obj).__name__}.{name} must be a finite number >= 0, got {value!r}",
        )


def _choice(obj: Any, name: str, allowed: tuple[str, ...]) -> None:
    value = getattr(obj, name)
    _require(value in allowed, f"{type(obj).__name__}.{name} must be one of {allowed}, got {value!r}")


@dataclass(frozen=True)
class EpuckSpec:
    """Dimensions and limits of a GCtronic e-puck, in SI units.

    The collision body is the PROTO's bounding cylinder; the wheels and the camera
    housing are visual only (see :mod:`pz_activetrack.sim.epuck` for the drive model).
    """

    body_radius_m: float = 0.037  # [e-puck] PROTO bounding cylinder (diameter 71-74 mm)
    body_height_m: float = 0.045  # [e-puck] PROTO bounding cylinder height
    wheel_radius_m: float = 0.0205  # [e-puck] guide (the PROTO uses 0.02)
    wheel_width_m: float = 0.003  # visual only
    axle_length_m: float = 0.052  # [e-puck] distance between the wheels
    mass_kg: float = 0.16  # [e-puck] guide: ~150-160 g
    max_wheel_speed_rad_s: float = 6.28  # [e-puck] motor limit, ~0.129 m/s at the rim
    # The collision cylinder floats this far above the floor: the drive sets body
    # velocities directly, so floor friction must not act on it (see epuck.py).
    ground_clearance_m: float = 0.001
    camera_position_m: tuple[float, float, float] = (0.03, 0.0, 0.028)  # [e-puck] PROTO
    # Eight IR proximity sensors, angles counter-clockwise from the heading (x forward,
    # y left), in the order ps0..ps7 of the real robot (10, 45, 90, 150 deg to the right,
    # then the mirror images on the left) [e-puck].
    ir_sensor_angles_rad: tuple[float, ...] = tuple(
        math.radians(a) for a in (-10.0, -45.0, -90.0, -150.0, 150.0, 90.0, 45.0, 10.0)
    )
    ir_range_m: float = 0.07  # [e-puck] Webots lookup table ends at 7 cm from the body
    ir_height_m: float = 0.034  # [e-puck] sensor ring height above the floor

    def __post_init__(self) -> None:
        _positive(
            self, "body_radius_m", "body_height_m", "wheel_radius_m", "wheel_width_m",
            "axle_length_m", "mass_kg", "max_wheel_speed_rad_s", "ir_range_m", "ir_height_m",
        )
        _non_negative(self, "ground_clearance_m")
        _require(len(self.camera_position_m) == 3, "EpuckSpec.camera_position_m must have 3 entries")

    @property
    def max_linear_speed_m_s(self) -> float:
        """Top forward speed, both wheels at the limit (m/s)."""
        return self.max_wheel_speed_rad_s * self.wheel_radius_m


@dataclass(frozen=True)
class CameraConfig:
    """The tracker's forward-facing RGB camera (mounted at ``EpuckSpec.camera_position_m``)."""

    width_px: int = 64  # [paper] 64 x 64 RGB
    height_px: int = 64  # [paper]
    fov_x_rad: float = 0.84  # [e-puck] PROTO horizontal field of view
    near_m: float = 0.005
    far_m: float = 20.0
    # "minimal" renders faster than "default" on lavapipe (docs/performance.md) and keeps the floor
    # texture, the robots' colours and simple diffuse shading: enough to learn from. The
    # background above the horizon is black with it, grey with "default".
    shader: Shader = "minimal"
    # Count the target's pixels (lost-target rule) from a mask that a shader derived
    # from the chosen one writes into the colour picture's alpha: one readback per step
    # instead of two; same image, same counts (pz_activetrack.rendering.mask_shader, tested).
    # False reads SAPIEN's segmentation picture.
    target_mask_in_alpha: bool = True

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            _require(
                isinstance(value, int) and not isinstance(value, bool) and 8 <= value <= 1024,
                f"CameraConfig.{name} must be an int in [8, 1024], got {value!r}",
            )
        _positive(self, "fov_x_rad", "near_m", "far_m")
        _require(self.fov_x_rad < math.pi, "CameraConfig.fov_x_rad must be below pi")
        _require(self.near_m < self.far_m, "CameraConfig.near_m must be smaller than far_m")
        _choice(self, "shader", SHADERS)
        _require(isinstance(self.target_mask_in_alpha, bool),
                 f"CameraConfig.target_mask_in_alpha must be True or False, got {self.target_mask_in_alpha!r}")


@dataclass(frozen=True)
class ObstacleSpec:
    """One static obstacle: a box (``size_m`` = full x, y, z extents) or an upright
    cylinder (``size_m`` = (diameter, diameter, height)), at planar pose ``(x, y, yaw)``."""

    shape: ObstacleShape
    position_m: tuple[float, float]
    size_m: tuple[float, float, float]
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        _choice(self, "shape", ("box", "cylinder"))
        _require(len(self.position_m) == 2, "ObstacleSpec.position_m must be (x, y)")
        _require(
            len(self.size_m) == 3 and all(s > 0 for s in self.size_m),
            f"ObstacleSpec.size_m must be three positive extents, got {self.size_m!r}",
        )


@dataclass(frozen=True)
class ObstacleField:
    """Random static obstacles, a new seeded layout at every reset (the obstacle setup).

    ``count`` boxes and upright cylinders are scattered uniformly over a disc of
    ``region_radius_m`` around the arena centre, none within ``start_clearance_m`` of
    either robot's start position and none closer than ``min_gap_m`` (surface to
    surface, bounding circles) to another, so that an e-puck (0.074 m) can always pass
    between two. All are taller than the e-puck (0.046 m): they block the robots and
    hide the target completely from the tracker's camera (at 0.028 m).
    """

    # 30 obstacles within 1.5 m of the centre (4 per square metre): the scripted targets'
    # curved paths mostly stay within that disc, and meet obstacles in most episodes.
    count: int = 30
    region_radius_m: float = 1.5
    start_clearance_m: float = 0.3
    min_gap_m: float = 0.15
    cylinder_fraction: float = 0.5
    box_side_m: tuple[float, float] = (0.05, 0.15)  # uniform range of each side
    cylinder_diameter_m: tuple[float, float] = (0.05, 0.12)
    height_m: tuple[float, float] = (0.06, 0.12)

    def __post_init__(self) -> None:
        _require(
            isinstance(self.count, int) and self.count >= 0,
            f"ObstacleField.count must be an int >= 0, got {self.count!r}",
        )
        _positive(self, "region_radius_m")
        _non_negative(self, "start_clearance_m", "min_gap_m")
        _require(0.0 <= self.cylinder_fraction <= 1.0, "ObstacleField.cylinder_fraction must be in [0, 1]")
        for name in ("box_side_m", "cylinder_diameter_m", "height_m"):
            low, high = getattr(self, name)
            _require(0 < low <= high, f"ObstacleField.{name} must be a range 0 < low <= high, got {(low, high)!r}")
            object.__setattr__(self, name, (float(low), float(high)))


@dataclass(frozen=True)
class WorldConfig:
    """The arena, the control period and the starting state."""

    # A walled square. 1000 control steps at the e-puck's top speed cover
    # 1000 * 0.032 s * 0.129 m/s = 4.1 m, less than the 5 m from the centre to a wall,
    # so a target started at the centre never reaches the wall in an episode.
    arena_size_m: float = 10.0
    wall_height_m: float = 0.08
    wall_thickness_m: float = 0.05
    floor_tile_m: float = 0.1  # checkerboard tile: motion is visible in the camera
    # The paper (Webots) gives no control period. 32 ms is the basic time step of
    # Webots' e-puck worlds and of the real robot's usual controller loop. Physics runs
    # in 2 sub-steps of 16 ms: the drive is exact to second order whatever the sub-step
    # (see epuck.py), and a robot at top speed moves 2 mm per sub-step, fine enough for
    # PhysX to resolve contacts without penetration (tests/test_kinematics.py); 4
    # sub-steps cost ~10 % of the env's step rate for no measurable gain.
    control_period_s: float = 0.032
    physics_substeps: int = 2
    # Start state: target ahead of the tracker at about the safe distance, in view.
    start_distance_m: float = 0.2  # [paper] the safe distance s
    start_distance_jitter_m: float = 0.02  # uniform +- around start_distance_m
    start_bearing_jitter_rad: float = 0.15  # target direction off the optical axis (fov/2 = 0.42)
    start_heading_jitter_rad: float = math.pi  # target heading: uniform +- (any direction)
    start_position_jitter_m: float = 0.1  # tracker position around the arena centre
    obstacles: tuple[ObstacleSpec, ...] = ()  # fixed obstacles, the same in every episode
    obstacle_field: ObstacleField | None = None  # random obstacles, a layout per episode
    # Draw all obstacles as one mesh (pz_activetrack.sim.meshes): the same shapes in one draw
    # instead of one per obstacle, a faster frame; off for the paper's obstacle setup,
    # whose images (and so its episodes) stay those of SAPIEN's own primitives.
    merge_obstacle_visuals: bool = False
    # How the robots look: "coloured" (a red target, a pale green tracker: the paper's
    # setups) or "epuck" (every robot as a real e-puck: look-alikes, as in the paper's
    # Webots world; pz_activetrack.sim.epuck_model).
    robot_appearance: RobotAppearance = "coloured"
    # Extra e-pucks that are not agents: physical (they collide and occlude), drawn like
    # the target, driven by a scripted policy (a name of pz_activetrack.policies.targets.
    # SCRIPTED_TARGETS) that observes the target as its anchor (scripted_targets.Wander).
    distractors: int = 0
    distractor_policy: str = "wander"
    # start distance of each distractor from the target (m), uniform; never between the
    # tracker and the target at the start (the target starts in view)
    distractor_start_ring_m: tuple[float, float] = (0.4, 0.8)
    # Domain randomisation, drawn per episode from reset(seed): floor texture and
    # colours, walls, light, robot tints, camera noise and pose jitter, with disjoint
    # train / test splits (pz_activetrack.randomization). Off by default (split None).
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)

    def __post_init__(self) -> None:
        _positive(
            self, "arena_size_m", "wall_height_m", "wall_thickness_m", "floor_tile_m",
            "control_period_s", "start_distance_m",
        )
        _non_negative(
            self, "start_distance_jitter_m", "start_bearing_jitter_rad",
            "start_heading_jitter_rad", "start_position_jitter_m",
        )
        _require(
            isinstance(self.physics_substeps, int) and self.physics_substeps >= 1,
            f"WorldConfig.physics_substeps must be an int >= 1, got {self.physics_substeps!r}",
        )
        _require(
            self.start_distance_m + self.start_position_jitter_m + 0.2 < self.arena_size_m / 2,
            "WorldConfig.arena_size_m is too small for the start distance",
        )
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        _require(
            self.obstacle_field is None or isinstance(self.obstacle_field, ObstacleField),
            "WorldConfig.obstacle_field must be None or an ObstacleField",
        )
        _require(isinstance(self.randomization, RandomizationConfig),
                 "WorldConfig.randomization must be a RandomizationConfig (or a dict of its fields)")
        _require(
            self.obstacle_field is None
            or self.obstacle_field.region_radius_m + 0.2 < self.arena_size_m / 2,
            "WorldConfig.obstacle_field.region_radius_m must leave room inside the arena walls",
        )
        _choice(self, "robot_appearance", ROBOT_APPEARANCES)
        _require(
            isinstance(self.distractors, int) and not isinstance(self.distractors, bool)
            and 0 <= self.distractors <= MAX_DISTRACTORS,
            f"WorldConfig.distractors must be an int in [0, {MAX_DISTRACTORS}], got {self.distractors!r}",
        )
        low, high = self.distractor_start_ring_m
        _require(0.15 <= low <= high, f"WorldConfig.distractor_start_ring_m must be a range 0.15 <= low <= high (m), "
                                      f"got {self.distractor_start_ring_m!r}")
        _require(self.distractors == 0 or high < self.arena_size_m / 2 - 0.5,
                 "WorldConfig.distractor_start_ring_m reaches beyond the arena walls: shrink it or enlarge the arena")
        object.__setattr__(self, "distractor_start_ring_m", (float(low), float(high)))

    @property
    def physics_timestep_s(self) -> float:
        return self.control_period_s / self.physics_substeps


@dataclass(frozen=True)
class TargetRewardConfig:
    """Shaping of the target's reward (ours; the paper's target is scripted).

    The target's reward is ``target_reward_scale * r_tracker`` (zero-sum at -1) plus the
    terms below, all zero by default, so the default game is exactly zero-sum. For a
    learned adversary, AD-VAT's *partial* zero-sum idea (Zhong et al., ICLR 2019: the game
    is zero-sum only near the tracker, far away the target is penalised) keeps it
    honest; see :func:`pz_activetrack.envs.rewards.target_reward` and
    ``train/adversary.py`` for the values used there.
    """

    # The reward the zero-sum term is taken from: "tracker" = the tracker's own reward
    # (the paper's, e.g. TD); "negative" = the negative-error reward -(e_d + e_a) of the
    # same step (dense: the target earns the tracker's current errors, as in AD-VAT,
    # whatever reward the tracker was trained with).
    zero_sum_with: str = "tracker"
    # paid by the target every step it is still tracked: with it, ending the episode (the
    # tracker losing the target) pays off for the target, which a positive zero-sum
    # stream alone (e_d + e_a >= 0) would never make worthwhile
    tracked_step_penalty: float = 0.0
    # paid to the target at the step the tracker loses it, if the target is within
    # near_distance_m then; lost farther away (an escape by distance), the target pays
    # tracked_step_penalty for every step left instead: hiding by distance earns nothing
    lost_bonus: float = 0.0
    # per step and per metre that the target is farther than near_distance_m from the tracker
    far_penalty_per_m: float = 0.0
    near_distance_m: float = 0.6  # 3 x the paper's safe distance
    # per step and per metre that the target is farther than region_radius_m from its start
    region_penalty_per_m: float = 0.0
    region_radius_m: float = 1.0
    # per step that the target touches a tracker: a target may dodge and hide, not push the
    # tracker away or pin itself against its camera
    touch_penalty: float = 0.0
    # per step, times the share of the tracker's sight lines to the target that are blocked
    # or out of view (1 - target_visible_fraction): a loss takes the target's pixels under
    # 8 in one step, which a target rarely stumbles on; half-hidden steps lead there and
    # are common, so this dense term shows the way to an escape
    hidden_reward: float = 0.0

    def __post_init__(self) -> None:
        for name in ("tracked_step_penalty", "lost_bonus", "far_penalty_per_m", "region_penalty_per_m",
                     "touch_penalty", "hidden_reward"):
            value = getattr(self, name)
            _require(isinstance(value, (int, float)) and math.isfinite(value) and value >= 0,
                     f"TargetRewardConfig.{name} must be a finite number >= 0, got {value!r}")
        _positive(self, "near_distance_m", "region_radius_m")
        _choice(self, "zero_sum_with", ("tracker", "negative"))


@dataclass(frozen=True)
class TargetObservationConfig:
    """What a target observes beyond the 15-vector (ours; the paper's target is scripted).

    Both parts are off by default, so the default observation is the 15-vector and every
    recorded episode replays. The layout (:mod:`scripted_targets.observation`) appends,
    after index 14:

    * ``scan_rays`` pairs ``(proximity, robot)``, one per ray: rays cast from the target's
      rim at the IR sensors' height, evenly spaced, the first straight ahead, then
      counter-clockwise; ``proximity = 1 - d / scan_range_m`` to the first surface
      (obstacle, wall or robot; 0: nothing within range) and ``robot`` 1 where that
      surface is a robot (tracker or distractor), else 0. Obstacles that break the line of
      sight and look-alikes to hide among are what a target needs to escape, and the
      8 IR sensors reach 7 cm only.
    * with ``tracker_view``, two numbers: the tracker's view of the target,
      ``log(1 + target_pixels) / log(1 + H * W)`` and ``target_visible_fraction`` (both
      in [0, 1], from the frame of the same step): AD-VAT's target is tracker-aware.
    """

    scan_rays: int = 0
    scan_range_m: float = 1.0  # beyond the ~0.5 m between obstacles on the crowded levels
    tracker_view: bool = False

    def __post_init__(self) -> None:
        _require(isinstance(self.scan_rays, int) and not isinstance(self.scan_rays, bool) and 0 <= self.scan_rays
                 <= MAX_SCAN_RAYS,
                 f"TargetObservationConfig.scan_rays must be an integer in [0, {MAX_SCAN_RAYS}], "
                 f"got {self.scan_rays!r}")
        _positive(self, "scan_range_m")
        _require(isinstance(self.tracker_view, bool),
                 f"TargetObservationConfig.tracker_view must be True or False, got {self.tracker_view!r}")


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines an episode of the tracking task."""

    # Teams: n_trackers trackers (tracker_0, ...) and n_targets targets (target_0, ...).
    # "fixed": tracker i follows target i mod n_targets (the paper's game, per pair; a
    # tracker whose target is lost leaves the episode); "coverage": the trackers share a
    # team reward, each target scored from its best-placed tracker (MATE-style), and the
    # episode ends when no target is covered (pz_activetrack.envs.teams).
    n_trackers: int = 1
    n_targets: int = 1
    assignment: Literal["fixed", "coverage"] = "fixed"
    action_type: ActionType = "discrete"  # [paper] both are studied
    # Discrete: each wheel takes one of 2k+1 equally spaced speeds in [-max, +max], so
    # (2k+1)^2 actions [paper]. The paper does not give k; k = 2 (speeds -max, -max/2, 0,
    # +max/2, +max; 25 actions) is our default.
    discrete_k: int = 2
    reward: RewardType = "td"  # [paper] the proposed temporal-difference reward
    safe_distance_m: float = 0.2  # [paper] s
    hint_margin_distance_m: float = 0.05  # [paper] margin 0.05
    hint_margin_angle_rad: float = 0.05  # [paper] the same 0.05, read as radians (2.9 deg)
    hint_goal_reward: float = 1.0  # [paper] c_g
    hint_move_reward: float = 0.5  # [paper] c_m
    hint_penalty: float = -1.2  # [paper] c_p
    max_cycles: int = 1000  # [paper] 1000 steps per episode
    # The target's reward is target_reward_scale * tracker reward: -1 is zero-sum.
    target_reward_scale: float = -1.0
    target_reward: TargetRewardConfig = field(default_factory=TargetRewardConfig)  # shaping, zero by default
    # the target's observation beyond the 15-vector (a scan, the tracker's view); off by default
    target_observation: TargetObservationConfig = field(default_factory=TargetObservationConfig)
    # The target's wheel speeds are limited to this fraction of the e-puck's limit: its
    # action space is Box(-f, f). 1 = an e-puck like the tracker; learned adversaries use
    # 0.6, the scripted targets' top speed (scripted_targets.DEFAULT_SPEED_RANGE), so they
    # cannot simply outrun the tracker.
    target_max_wheel_fraction: float = 1.0
    # Lost-target rule: the episode ends when fewer than lost_min_pixels pixels of the
    # target are visible in the tracker's camera for lost_patience_steps consecutive
    # steps. At 64 x 64 the target covers ~700 px at 0.2 m and drops under 8 px beyond
    # ~1.3 m or when (almost) fully outside the view or occluded. 0 disables the rule
    # (episodes then always run to max_cycles; e.g. to study a target policy alone).
    lost_min_pixels: int = 8
    lost_patience_steps: int = 1
    # Out-of-range continuous actions are rejected by default (they signal a scaling bug,
    # e.g. rad/s instead of [-1, 1]); set True to clip them into the box instead.
    clip_actions: bool = False
    # The tracker's image as the learner wants it: uint8 in [0, 255] (what the camera
    # gives; SB3 scales it itself) or float32 in [0, 1] (e.g. RLlib's CNN); height x width x
    # channels, or channels first (AgileRL, TorchRL/Tianshou CNNs).
    image_dtype: Literal["uint8", "float32"] = "uint8"
    image_layout: Literal["hwc", "chw"] = "hwc"
    render_mode: str | None = None
    render_size_px: int = 480  # overview frame for render_mode="rgb_array"
    epuck: EpuckSpec = field(default_factory=EpuckSpec)
    camera: CameraConfig = field(default_factory=CameraConfig)
    world: WorldConfig = field(default_factory=WorldConfig)

    def __post_init__(self) -> None:
        _choice(self, "action_type", ACTION_TYPES)
        _choice(self, "reward", REWARD_TYPES)
        _require(
            isinstance(self.lost_min_pixels, int) and not isinstance(self.lost_min_pixels, bool)
            and self.lost_min_pixels >= 0,
            f"EnvConfig.lost_min_pixels must be an int >= 0, got {self.lost_min_pixels!r}",
        )
        for name in ("discrete_k", "max_cycles", "lost_patience_steps", "render_size_px"):
            value = getattr(self, name)
            _require(
                isinstance(value, int) and not isinstance(value, bool) and value >= 1,
                f"EnvConfig.{name} must be an int >= 1, got {value!r}",
            )
        _positive(self, "safe_distance_m", "hint_margin_distance_m", "hint_margin_angle_rad")
        _require(
            isinstance(self.target_max_wheel_fraction, (int, float)) and 0 < self.target_max_wheel_fraction <= 1,
            f"EnvConfig.target_max_wheel_fraction must be in (0, 1], got {self.target_max_wheel_fraction!r}",
        )
        for name in ("hint_goal_reward", "hint_move_reward", "hint_penalty", "target_reward_scale"):
            value = getattr(self, name)
            _require(
                isinstance(value, (int, float)) and math.isfinite(value),
                f"EnvConfig.{name} must be a finite number, got {value!r}",
            )
        for name in ("n_trackers", "n_targets"):
            value = getattr(self, name)
            _require(isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= MAX_TEAM_SIZE,
                     f"EnvConfig.{name} must be an int in [1, {MAX_TEAM_SIZE}], got {value!r}")
        _choice(self, "assignment", ASSIGNMENTS)
        _choice(self, "image_dtype", IMAGE_DTYPES)
        _choice(self, "image_layout", IMAGE_LAYOUTS)
        _require(
            self.render_mode is None or self.render_mode in RENDER_MODES,
            f"EnvConfig.render_mode must be None or one of {RENDER_MODES}, got {self.render_mode!r}",
        )
        for name, cls in (("epuck", EpuckSpec), ("camera", CameraConfig), ("world", WorldConfig),
                          ("target_reward", TargetRewardConfig), ("target_observation", TargetObservationConfig)):
            _require(
                isinstance(getattr(self, name), cls),
                f"EnvConfig.{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}",
            )

    @property
    def tracker_names(self) -> tuple[str, ...]:
        return tuple(f"tracker_{i}" for i in range(self.n_trackers))

    @property
    def target_names(self) -> tuple[str, ...]:
        return tuple(f"target_{j}" for j in range(self.n_targets))

    def assigned_target(self, tracker_index: int) -> int:
        """The target a tracker follows (and is scored on, with fixed assignment)."""
        return tracker_index % self.n_targets

    @property
    def wheel_speed_levels(self) -> int:
        """Number of speeds per wheel in the discrete action space (2k+1)."""
        return 2 * self.discrete_k + 1

    @classmethod
    def from_kwargs(cls, config: EnvConfig | None = None, **kwargs: Any) -> EnvConfig:
        """Build a config from keyword overrides on ``config`` (or the defaults).

        Nested parts accept a dataclass or a dict of overrides, e.g.
        ``world={"arena_size_m": 4.0}``. Unknown names raise ``TypeError`` listing the
        valid ones.
        """
        base = config if config is not None else cls()
        if not isinstance(base, cls):
            raise UnknownOptionError(f"config must be an EnvConfig, got {type(base).__name__}")
        nested = {"epuck": EpuckSpec, "camera": CameraConfig, "world": WorldConfig,
                  "target_reward": TargetRewardConfig, "target_observation": TargetObservationConfig}
        _check_names(cls, kwargs)
        updates: dict[str, Any] = {}
        for name, value in kwargs.items():
            if name in nested and isinstance(value, Mapping):
                sub = getattr(base, name)
                value = dict(value)
                if name == "world" and "obstacles" in value:
                    value["obstacles"] = tuple(
                        o if isinstance(o, ObstacleSpec) else ObstacleSpec(**o)
                        for o in value["obstacles"]
                    )
                if name == "world" and isinstance(value.get("obstacle_field"), Mapping):
                    _check_names(ObstacleField, value["obstacle_field"])
                    value["obstacle_field"] = ObstacleField(**value["obstacle_field"])
                if name == "world" and isinstance(value.get("randomization"), Mapping):
                    value["randomization"] = dataclasses.replace(sub.randomization, **_checked(
                        RandomizationConfig, value["randomization"]))
                _check_names(nested[name], value)
                value = dataclasses.replace(sub, **value)
            updates[name] = value
        return dataclasses.replace(base, **updates)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict; :meth:`from_dict` rebuilds it."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EnvConfig:
        """The config saved by :meth:`to_dict` (e.g. in a run's ``config.json``). Fields
        the saved config predates get their defaults, which keep earlier behaviour
        (every field added to v0 is neutral by default, see the env's version history);
        a field this version does not know raises :class:`UnknownOptionError`."""
        return _from_dict(cls, data)


_NESTED: dict[str, type] = {"epuck": EpuckSpec, "camera": CameraConfig, "world": WorldConfig,
                            "target_reward": TargetRewardConfig, "target_observation": TargetObservationConfig,
                            "obstacle_field": ObstacleField,
                            "randomization": RandomizationConfig}


def _from_dict(cls: type, data: Mapping[str, Any]):
    """Rebuild a config dataclass from its ``asdict`` form (JSON lists back to tuples)."""
    _check_names(cls, data)
    values: dict[str, Any] = {}
    for name, value in data.items():
        if name in _NESTED and isinstance(value, Mapping):
            value = _from_dict(_NESTED[name], value)
        elif name == "obstacles":
            value = tuple(o if isinstance(o, ObstacleSpec) else _from_dict(ObstacleSpec, o) for o in value)
        elif isinstance(value, list):
            value = tuple(value)
        values[name] = value
    return cls(**values)


def _checked(cls: type, kwargs: Mapping[str, Any]) -> dict[str, Any]:
    _check_names(cls, kwargs)
    return dict(kwargs)


def _check_names(cls: type, kwargs: Mapping[str, Any]) -> None:
    valid = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(kwargs) - valid)
    if unknown:
        raise UnknownOptionError(
            f"unknown {cls.__name__} option(s) {unknown}; valid options: {sorted(valid)}"
        )

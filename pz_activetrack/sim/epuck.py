"""The e-puck robot: differential-drive kinematics and its SAPIEN body.

Drive model
-----------
Each robot is **one dynamic rigid body** (the PROTO's bounding cylinder, radius
0.037 m, height 0.045 m, 0.16 kg) simulated by SAPIEN's PhysX, with linear z and angular
x/y locked (it cannot tip or leave the floor), gravity and damping off. Before every
physics sub-step the body's linear and angular velocity are set from the two commanded
wheel angular velocities by differential-drive kinematics,

    v     = r (w_l + w_r) / 2                 (m/s, along the heading)
    omega = r (w_r - w_l) / L                 (rad/s, counter-clockwise)

with wheel radius r and axle length L, the linear velocity pointing along the heading
at the *middle* of the sub-step (theta + omega dt / 2), which makes straight runs and
circles exact to second order. PhysX's contact solver then stops the body at walls,
obstacles and the other robot (no penetration, pushing is possible). The cylinder floats
``ground_clearance_m`` (1 mm) above the floor so floor friction never acts on it; the
wheels are drawn touching the floor. There is no wheel slip, motor dynamics or
acceleration limit: the commanded speed is reached at once, as Webots' e-puck motors
do within one 32 ms step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sapien

from ..config import EpuckSpec
from .epuck_model import add_visuals, tint_body

# Rotation taking SAPIEN's cylinder axis (x) to z (upright).
_X_TO_Z = (math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0)

TRACKER_COLOR = (0.55, 0.75, 0.55, 1.0)  # pale green, like the e-puck's PCB
TARGET_COLOR = (0.85, 0.08, 0.08, 1.0)  # saturated red: distinct from floor and tracker


def body_velocity(left_rad_s: float, right_rad_s: float, spec: EpuckSpec) -> tuple[float, float]:
    """Differential-drive kinematics: wheel speeds (rad/s) -> (v m/s, omega rad/s)."""
    v = spec.wheel_radius_m * (left_rad_s + right_rad_s) / 2.0
    omega = spec.wheel_radius_m * (right_rad_s - left_rad_s) / spec.axle_length_m
    return v, omega


def ideal_pose_after(
    pose: tuple[float, float, float], left_rad_s: float, right_rad_s: float, duration_s: float,
    spec: EpuckSpec,
) -> tuple[float, float, float]:
    """Closed-form planar pose (x, y, yaw) after driving constant wheel speeds."""
    x, y, yaw = pose
    v, omega = body_velocity(left_rad_s, right_rad_s, spec)
    if abs(omega) < 1e-12:
        return x + v * duration_s * math.cos(yaw), y + v * duration_s * math.sin(yaw), yaw
    radius = v / omega
    yaw_end = yaw + omega * duration_s
    return (
        x + radius * (math.sin(yaw_end) - math.sin(yaw)),
        y - radius * (math.cos(yaw_end) - math.cos(yaw)),
        yaw_end,
    )


def yaw_from_quaternion(q: np.ndarray) -> float:
    """Heading (rad) of a SAPIEN quaternion (w, x, y, z) of a body rotating about z."""
    w, x, y, z = q.tolist()  # Python floats (float64), as float(c) would give
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def planar_pose(x: float, y: float, yaw: float, spec: EpuckSpec):
    """SAPIEN pose of a robot frame at (x, y) with heading yaw; the frame sits on the floor."""
    return sapien.Pose([x, y, 0.0], [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


@dataclass
class Epuck:
    """One e-puck in a scene: its entity, its rigid body and its wheel command."""

    name: str
    entity: object  # sapien.Entity
    body: object  # sapien.physx.PhysxRigidDynamicComponent
    spec: EpuckSpec
    wheel_speeds_rad_s: tuple[float, float] = (0.0, 0.0)
    appearance: str = "coloured"  # one of epuck_model.ROBOT_APPEARANCES
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)  # body colour of "coloured"
    materials: dict = field(default_factory=dict)  # render materials by part name ("body", ...)
    # the world's per-step pose readings (TrackingWorld.pose), cleared when the robot is placed
    pose_cache: dict | None = None

    @classmethod
    def build(cls, scene, name: str, spec: EpuckSpec, color: tuple[float, float, float, float],
              heading_marker: bool = True, appearance: str = "coloured",
              body_tint: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> Epuck:
        """Add an e-puck to ``scene``: the collision cylinder and the visual model of
        ``appearance`` (see :mod:`pz_activetrack.sim.epuck_model`; ``color`` is the body
        colour of ``"coloured"``, ``body_tint`` multiplies the body colour)."""
        builder = scene.create_actor_builder()
        half_h = spec.body_height_m / 2
        body_z = spec.ground_clearance_m + half_h
        upright = sapien.Pose([0.0, 0.0, body_z], _X_TO_Z)
        density = spec.mass_kg / (math.pi * spec.body_radius_m**2 * spec.body_height_m)
        builder.add_cylinder_collision(
            upright, radius=spec.body_radius_m, half_length=half_h, density=density
        )
        materials = add_visuals(builder, spec, appearance, color, heading_marker, body_tint)
        builder.set_physx_body_type("dynamic")
        entity = builder.build(name=name)
        body = entity.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
        body.set_locked_motion_axes([False, False, True, True, True, False])
        body.set_disable_gravity(True)
        body.set_linear_damping(0.0)
        body.set_angular_damping(0.0)
        body.set_sleep_threshold(0.0)  # never sleep: velocities are set every sub-step
        return cls(name=name, entity=entity, body=body, spec=spec, appearance=appearance, color=tuple(color),
                   materials=materials)

    def set_body_tint(self, rgb: tuple[float, float, float]) -> None:
        """Re-colour the body in place: its appearance's colour times ``rgb`` (e.g. a new
        tint per episode); takes effect at the next ``scene.update_render()``."""
        tint_body(self.materials["body"], self.appearance, self.color, rgb)

    # -- state -----------------------------------------------------------------
    def pose2d(self) -> tuple[float, float, float]:
        """Planar pose (x m, y m, yaw rad) of the robot frame."""
        pose = self.entity.get_pose()
        x, y, _ = pose.p.tolist()
        return x, y, yaw_from_quaternion(pose.q)

    def place(self, x: float, y: float, yaw: float) -> None:
        """Teleport to a planar pose, at rest, with a zero wheel command."""
        if self.pose_cache is not None:
            self.pose_cache.clear()
        self.entity.set_pose(planar_pose(x, y, yaw, self.spec))
        self.body.set_linear_velocity([0.0, 0.0, 0.0])
        self.body.set_angular_velocity([0.0, 0.0, 0.0])
        self.wheel_speeds_rad_s = (0.0, 0.0)

    # -- drive -----------------------------------------------------------------
    def command(self, left_rad_s: float, right_rad_s: float) -> None:
        """Set the wheel angular velocities (rad/s), clipped to the motor limit."""
        limit = self.spec.max_wheel_speed_rad_s
        self.wheel_speeds_rad_s = (
            float(min(max(left_rad_s, -limit), limit)),
            float(min(max(right_rad_s, -limit), limit)),
        )

    def apply_drive(self, dt_s: float) -> None:
        """Set body velocities for the next physics sub-step of length ``dt_s``."""
        v, omega = body_velocity(*self.wheel_speeds_rad_s, self.spec)
        qw, _, _, qz = self.entity.get_pose().q.tolist()  # a pure rotation about z: roll, pitch locked
        yaw_mid = 2.0 * math.atan2(qz, qw) + omega * dt_s / 2.0
        self.body.set_linear_velocity([v * math.cos(yaw_mid), v * math.sin(yaw_mid), 0.0])
        self.body.set_angular_velocity([0.0, 0.0, omega])

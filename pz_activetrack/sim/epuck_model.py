"""The e-puck's visual model: what a robot looks like in the cameras (never how it moves).

Two appearances, :data:`ROBOT_APPEARANCES`:

* ``"coloured"``: a body cylinder in the colour the caller gives (one per role, so the
  tracker and the target differ), two black wheel discs and an optional dark heading bar.
  Every paper setup was recorded with it, so it is built shape for shape, material for
  material, as it always was.
* ``"epuck"``: the real robot, the same for every robot: a pale body standing for the
  clear plastic shell, the green top PCB, a ring of eight red LEDs round its edge, two
  wheels with dark tyres on light hubs, and the camera lens at the front. Only an
  optional body tint (domain randomisation) tells robots apart.

Rendering cost: the env renders the tracker's 64 x 64 frame every step on lavapipe (on
the CPU), where every visual shape is a draw of its own, costing tens of microseconds
whatever its size, and every vertex is shaded on the CPU too. The ``"epuck"`` look is
therefore two shapes per robot, fewer than ``"coloured"``'s four, with about as many
vertices: the body cylinder with a plain material, and ONE triangle mesh holding
everything else, its faces coloured by a one-row texture atlas of flat colours. The body
stays a shape of its own because SAPIEN's shaders take a textured material's colour from
the texture alone (``base_color`` is then ignored), and the body must stay re-tintable
through ``material.base_color``. ``scripts/epuck_look.py --bench`` measures both looks.

The robot's own camera sits inside the body (``EpuckSpec.camera_position_m``), 7 mm
behind the front surface, which is thus beyond the camera's 5 mm near plane: a part
there that faced the camera would hide its view. None does. Back faces are culled, the
body cylinder shows the camera only its inside, the lens housing is an open box round
the camera's line of sight (its back left out), and the other parts are behind the
camera or above its field of view.

Sizes are the real robot's where they show at 64 x 64, enlarged where a true size would
vanish below a pixel at the working distance (0.2 m: about 2.2 mm per pixel); each
constant says which.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import sapien
from sapien import render

from ..config import EpuckSpec

ROBOT_APPEARANCES: tuple[str, ...] = ("coloured", "epuck")

# Rotation taking SAPIEN's cylinder axis (x) to z (upright) and to y (wheel axle).
_X_TO_Z = (math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0)
_X_TO_Y = (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5))

# -- "coloured" --------------------------------------------------------------------
WHEEL_COLOR = (0.08, 0.08, 0.08, 1.0)
COLOURED_WHEEL_GAP_M = 0.0005  # wheels drawn just outside the body so they show
HEADING_BAR_HALF_WIDTH_M = 0.004
HEADING_BAR_HALF_HEIGHT_M = 0.001

# -- "epuck": colours (linear RGB; SAPIEN's shaders apply the display gamma) ---------
# The shell is clear plastic; the shaders have no transparency, so a pale, slightly
# bluish white stands for it (distinct from the light floor tiles, which are yellowish).
EPUCK_BODY_COLOR = (0.86, 0.90, 0.97, 1.0)
# Light scattered inside clear plastic makes the shell look lit from within: a faint
# emission (this fraction of the body colour) keeps its sides whitish where the top
# light grazes them, brighter than the floor's light tiles.
EPUCK_BODY_GLOW = 0.3
EPUCK_PCB_COLOR = (0.06, 0.42, 0.14)
EPUCK_LED_COLOR = (0.95, 0.04, 0.03)
EPUCK_TYRE_COLOR = (0.04, 0.04, 0.04)
EPUCK_HUB_COLOR = (0.62, 0.64, 0.66)
EPUCK_LENS_HOUSING_COLOR = (0.12, 0.12, 0.12)
EPUCK_LENS_COLOR = (0.01, 0.01, 0.02)
EPUCK_MARKER_COLOR = (0.03, 0.03, 0.03)

# -- "epuck": sizes -----------------------------------------------------------------
# The PCB: a disc over the body top whose edge shows from the side as a green band.
# Drawn 4.5 mm thick (the board is 1.6 mm, plus components) so the band is about two
# pixel rows at 0.2 m; it overhangs the body a little to hide the body's top edge.
EPUCK_PCB_THICKNESS_M = 0.0045
EPUCK_PCB_ABOVE_BODY_M = 0.001  # its top face clears the body's top face (no z-fighting)
EPUCK_PCB_OVERHANG_M = 0.0004
EPUCK_PCB_SEGMENTS = 32  # as SAPIEN's cylinder primitive: the band covers the body's edge
# Eight LEDs, evenly round the PCB edge from the front (LED0) [e-puck]. Each is a red
# patch wrapping the edge, down the band and onto the top face: 5 mm wide (the real
# ones are ~2 mm, but shine through a light guide), so about two pixels at 0.2 m.
EPUCK_LED_COUNT = 8
EPUCK_LED_WIDTH_M = 0.005
EPUCK_LED_HEIGHT_M = 0.0035  # from the top face down the band
EPUCK_LED_DEPTH_M = 0.0035  # from the edge in, on the top face
# Flat details (LEDs, heading bar, lens) float this far off the face they lie on: no
# depth fighting, no visible step.
EPUCK_DECAL_PROUD_M = 0.0002
# Wheels: at the sides, just outside the body (the real ones sit in cut-outs of the
# shell, which a solid cylinder cannot show), touching the floor.
EPUCK_WHEEL_GAP_M = 0.0005
EPUCK_HUB_RADIUS_M = 0.0160  # inside it the light hub, outside it the dark tyre
EPUCK_WHEEL_SEGMENTS = 12
# The camera: a dark housing on the front of the shell around the lens, centred on
# EpuckSpec.camera_position_m (y, z) [e-puck]; enlarged to show as a few pixels.
EPUCK_LENS_HOUSING_HALF_WIDTH_M = 0.0045
EPUCK_LENS_HOUSING_HALF_HEIGHT_M = 0.0035
EPUCK_LENS_HOUSING_PROUD_M = 0.0008  # how far it stands out of the shell
EPUCK_LENS_RADIUS_M = 0.002
EPUCK_LENS_SEGMENTS = 8

# One texel per flat colour; UVs point at texel centres, sampled "nearest".
_ATLAS = (EPUCK_PCB_COLOR, EPUCK_LED_COLOR, EPUCK_TYRE_COLOR, EPUCK_HUB_COLOR,
          EPUCK_LENS_HOUSING_COLOR, EPUCK_LENS_COLOR, EPUCK_MARKER_COLOR)
_PCB, _LED, _TYRE, _HUB, _HOUSING, _LENS, _MARKER = range(len(_ATLAS))


def body_color(appearance: str, color: tuple[float, float, float, float],
               body_tint: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> list[float]:
    """RGBA of the body material: the appearance's body colour times ``body_tint``."""
    if appearance not in ROBOT_APPEARANCES:
        raise ValueError(f"appearance must be one of {ROBOT_APPEARANCES}, got {appearance!r}")
    base = color if appearance == "coloured" else EPUCK_BODY_COLOR
    if tuple(body_tint) == (1.0, 1.0, 1.0):
        return list(base)
    return [base[0] * body_tint[0], base[1] * body_tint[1], base[2] * body_tint[2], base[3]]


def tint_body(material: render.RenderMaterial, appearance: str, color: tuple[float, float, float, float],
              body_tint: tuple[float, float, float]) -> None:
    """Set the body material's colour (and, for "epuck", its glow) for ``body_tint``."""
    material.base_color = body_color(appearance, color, body_tint)
    if appearance == "epuck":
        r, g, b, _ = material.base_color
        material.emission = [EPUCK_BODY_GLOW * r, EPUCK_BODY_GLOW * g, EPUCK_BODY_GLOW * b, 1.0]


def add_visuals(builder, spec: EpuckSpec, appearance: str, color: tuple[float, float, float, float],
                heading_marker: bool, body_tint: tuple[float, float, float] = (1.0, 1.0, 1.0),
                ) -> dict[str, render.RenderMaterial]:
    """Add the visual shapes of ``appearance`` to a SAPIEN actor builder (not the
    collision) and return their materials by part name; ``"body"`` in both looks, so
    a caller can re-tint the body later through its ``base_color``. ``color`` is the
    body colour of ``"coloured"``; ``"epuck"`` ignores it."""
    if appearance == "coloured":
        body = render.RenderMaterial(base_color=body_color(appearance, color, body_tint))
        return _add_coloured(builder, spec, body, heading_marker)
    body = render.RenderMaterial()
    tint_body(body, appearance, color, body_tint)
    return _add_epuck(builder, spec, body, heading_marker)


def _body_pose(spec: EpuckSpec) -> sapien.Pose:
    return sapien.Pose([0.0, 0.0, spec.ground_clearance_m + spec.body_height_m / 2], _X_TO_Z)


def _add_coloured(builder, spec: EpuckSpec, body: render.RenderMaterial, heading_marker: bool,
                  ) -> dict[str, render.RenderMaterial]:
    half_h = spec.body_height_m / 2
    body_z = spec.ground_clearance_m + half_h
    builder.add_cylinder_visual(_body_pose(spec), radius=spec.body_radius_m, half_length=half_h, material=body)
    materials = {"body": body}
    for side, part in ((1.0, "wheel_left"), (-1.0, "wheel_right")):
        materials[part] = render.RenderMaterial(base_color=list(WHEEL_COLOR))
        builder.add_cylinder_visual(
            # visual only: the kinematics use axle_length_m
            sapien.Pose([0.0, side * (spec.body_radius_m + spec.wheel_width_m / 2 + COLOURED_WHEEL_GAP_M),
                         spec.wheel_radius_m], _X_TO_Y),
            radius=spec.wheel_radius_m, half_length=spec.wheel_width_m / 2, material=materials[part],
        )
    if heading_marker:  # a dark bar on the top, front half: shows the heading from above
        materials["heading_marker"] = render.RenderMaterial(base_color=list(WHEEL_COLOR))
        builder.add_box_visual(
            sapien.Pose([spec.body_radius_m * 0.45, 0.0, body_z + half_h + 0.001]),
            half_size=[spec.body_radius_m * 0.35, HEADING_BAR_HALF_WIDTH_M, HEADING_BAR_HALF_HEIGHT_M],
            material=materials["heading_marker"],
        )
    return materials


def _add_epuck(builder, spec: EpuckSpec, body: render.RenderMaterial, heading_marker: bool,
               ) -> dict[str, render.RenderMaterial]:
    builder.add_cylinder_visual(_body_pose(spec), radius=spec.body_radius_m,
                                half_length=spec.body_height_m / 2, material=body, name="body")
    details = render.RenderMaterial(base_color=[1.0, 1.0, 1.0, 1.0])
    texels = np.full((1, len(_ATLAS), 4), 255, np.uint8)
    texels[0, :, :3] = np.round(np.array(_ATLAS) * 255.0)
    details.base_color_texture = render.RenderTexture2D(texels, "R8G8B8A8Unorm", filter_mode="nearest")
    mesh = detail_mesh(spec, heading_marker)
    shape = render.RenderShapeTriangleMesh(*mesh, details)
    shape.name = "details"
    _attach_when_built(builder, shape)
    return {"body": body, "details": details}


def _attach_when_built(builder, shape) -> None:
    """Have ``builder`` put ``shape`` into the render body it builds: SAPIEN 3.0's
    ActorBuilder takes meshes only from files, so its one render-body factory of this
    builder instance is wrapped."""
    build_render_component = builder.build_render_component

    def build_with_shape():
        component = build_render_component()
        component.attach(shape)
        return component

    builder.build_render_component = build_with_shape


class _Mesh:
    """Flat-coloured faces (one texel each), wound counter-clockwise seen from outside."""

    def __init__(self) -> None:
        self.positions: list[np.ndarray] = []
        self.normals: list[np.ndarray] = []
        self.uvs: list[tuple[float, float]] = []
        self.triangles: list[tuple[int, int, int]] = []

    def polygon(self, points, cell: int, outward, normals=None) -> None:
        """A convex polygon (points in order, either way round) facing ``outward``;
        ``normals`` per point for smooth shading, else the face normal."""
        points = [np.asarray(p, np.float64) for p in points]
        outward = np.asarray(outward, np.float64)
        if normals is None:
            normals = [outward / np.linalg.norm(outward)] * len(points)
        area = np.zeros(3)
        for a, b in zip(points, points[1:] + points[:1], strict=True):
            area += np.cross(a, b)
        if np.dot(area, outward) < 0:  # make the winding counter-clockwise from outside
            points, normals = points[::-1], list(normals)[::-1]
        first = len(self.positions)
        u = (cell + 0.5) / len(_ATLAS)
        for p, n in zip(points, normals, strict=True):
            self.positions.append(p)
            self.normals.append(np.asarray(n, np.float64))
            self.uvs.append((u, 0.5))
        for i in range(1, len(points) - 1):
            self.triangles.append((first, first + i, first + i + 1))

    def arrays(self):
        """(vertices, triangles, normals, uvs), each distinct vertex once: adjacent faces
        that share position, normal and colour share vertices (lavapipe shades vertices
        on the CPU, so fewer of them is a cheaper frame)."""
        rows = np.concatenate([np.array(self.positions), np.array(self.normals), np.array(self.uvs)], axis=1)
        unique, inverse = np.unique(rows.astype(np.float32), axis=0, return_inverse=True)
        triangles = inverse.reshape(-1)[np.array(self.triangles)]
        return (np.ascontiguousarray(unique[:, :3]), triangles.astype(np.uint32),
                np.ascontiguousarray(unique[:, 3:6]), np.ascontiguousarray(unique[:, 6:8]))


@functools.lru_cache(maxsize=8)
def detail_mesh(spec: EpuckSpec, heading_marker: bool):
    """(vertices, triangles, normals, uvs) of everything but the body, in the robot frame
    (x forward, z up, origin on the floor): PCB, LEDs, wheels, lens, heading marker.
    Cached and read-only: the same for every robot of a spec, and building it takes ~30 ms
    of Python, which scenes rebuilt at every reset (obstacles, randomised floors) would
    otherwise pay per robot and episode."""
    arrays = _build_detail_mesh(spec, heading_marker)
    for array in arrays:
        array.setflags(write=False)
    return arrays


def _build_detail_mesh(spec: EpuckSpec, heading_marker: bool):
    mesh = _Mesh()
    _pcb(mesh, spec)
    _leds(mesh, spec)
    for side in (1.0, -1.0):
        _wheel(mesh, spec, side)
    _lens(mesh, spec)
    if heading_marker:  # a dark bar on the top, front half, as in "coloured"
        r, z = spec.body_radius_m, _pcb_top_z(spec) + EPUCK_DECAL_PROUD_M
        x0, x1, hw = r * 0.1, r * 0.8, HEADING_BAR_HALF_WIDTH_M
        mesh.polygon([(x0, -hw, z), (x1, -hw, z), (x1, hw, z), (x0, hw, z)], _MARKER, (0, 0, 1))
    return mesh.arrays()


def _pcb_top_z(spec: EpuckSpec) -> float:
    return spec.ground_clearance_m + spec.body_height_m + EPUCK_PCB_ABOVE_BODY_M


def _circle(n: int, radius: float, phase: float = 0.0):
    return [(radius * math.cos(phase + 2 * math.pi * i / n), radius * math.sin(phase + 2 * math.pi * i / n))
            for i in range(n)]


def _pcb(mesh: _Mesh, spec: EpuckSpec) -> None:
    top = _pcb_top_z(spec)
    bottom = top - EPUCK_PCB_THICKNESS_M
    # the polygon's flat sides lie outside the body's circle (the body is a 32-gon too)
    radius = (spec.body_radius_m + EPUCK_PCB_OVERHANG_M) / math.cos(math.pi / EPUCK_PCB_SEGMENTS)
    ring = _circle(EPUCK_PCB_SEGMENTS, radius)
    mesh.polygon([(x, y, top) for x, y in ring], _PCB, (0, 0, 1))
    for (xa, ya), (xb, yb) in zip(ring, ring[1:] + ring[:1], strict=True):
        na, nb = (xa / radius, ya / radius, 0.0), (xb / radius, yb / radius, 0.0)
        mesh.polygon([(xa, ya, bottom), (xb, yb, bottom), (xb, yb, top), (xa, ya, top)], _PCB,
                     (xa + xb, ya + yb, 0.0), normals=[na, nb, nb, na])


def _open_box(mesh: _Mesh, lo, hi, cell: int) -> None:
    """The box [lo, hi] (robot frame) without its back (-x) face."""
    for axis in range(3):
        for sign, bound in ((-1.0, lo), (1.0, hi)):
            if axis == 0 and sign < 0:
                continue
            u, v = (axis + 1) % 3, (axis + 2) % 3
            corners = []
            for cu, cv in ((lo[u], lo[v]), (hi[u], lo[v]), (hi[u], hi[v]), (lo[u], hi[v])):
                p = [0.0, 0.0, 0.0]
                p[axis], p[u], p[v] = bound[axis], cu, cv
                corners.append(p)
            outward = [0.0, 0.0, 0.0]
            outward[axis] = sign
            mesh.polygon(corners, cell, outward)


def _leds(mesh: _Mesh, spec: EpuckSpec) -> None:
    """Each LED: two red quads just proud of the PCB, one on its edge band and one on its
    top face (an LED block's side walls would add vertices and never show a pixel)."""
    top = _pcb_top_z(spec) + EPUCK_DECAL_PROUD_M
    bottom = top - EPUCK_DECAL_PROUD_M - EPUCK_LED_HEIGHT_M
    edge = spec.body_radius_m + EPUCK_PCB_OVERHANG_M
    outer = edge / math.cos(math.pi / EPUCK_PCB_SEGMENTS) + EPUCK_DECAL_PROUD_M  # outside the band's corners too
    inner = edge - EPUCK_LED_DEPTH_M
    for k in range(EPUCK_LED_COUNT):
        a = 2 * math.pi * k / EPUCK_LED_COUNT
        radial = np.array([math.cos(a), math.sin(a), 0.0])
        half = EPUCK_LED_WIDTH_M / 2 * np.array([-math.sin(a), math.cos(a), 0.0])
        z_top, z_bottom = np.array([0.0, 0.0, top]), np.array([0.0, 0.0, bottom])
        mesh.polygon([outer * radial - half + z_bottom, outer * radial + half + z_bottom,
                      outer * radial + half + z_top, outer * radial - half + z_top], _LED, radial)
        mesh.polygon([inner * radial - half + z_top, inner * radial + half + z_top,
                      outer * radial + half + z_top, outer * radial - half + z_top], _LED, (0.0, 0.0, 1.0))


def _wheel(mesh: _Mesh, spec: EpuckSpec, side: float) -> None:
    inner = side * (spec.body_radius_m + EPUCK_WHEEL_GAP_M)
    outer = inner + side * spec.wheel_width_m
    r, zc, n = spec.wheel_radius_m, spec.wheel_radius_m, EPUCK_WHEEL_SEGMENTS
    tyre = _circle(n, r)
    hub = _circle(n, EPUCK_HUB_RADIUS_M)
    mesh.polygon([(x, outer, zc + z) for x, z in hub], _HUB, (0, side, 0))
    mesh.polygon([(x, inner, zc + z) for x, z in tyre], _TYRE, (0, -side, 0))
    for i in range(n):
        j = (i + 1) % n
        (xa, za), (xb, zb) = tyre[i], tyre[j]
        (ha, ga), (hb, gb) = hub[i], hub[j]
        mesh.polygon([(ha, outer, zc + ga), (hb, outer, zc + gb), (xb, outer, zc + zb), (xa, outer, zc + za)],
                     _TYRE, (0, side, 0))
        mesh.polygon([(xa, inner, zc + za), (xb, inner, zc + zb), (xb, outer, zc + zb), (xa, outer, zc + za)],
                     _TYRE, (xa + xb, 0.0, za + zb), normals=[(xa / r, 0, za / r), (xb / r, 0, zb / r)] * 2)


def _lens(mesh: _Mesh, spec: EpuckSpec) -> None:
    _, cy, cz = spec.camera_position_m
    hw, hh = EPUCK_LENS_HOUSING_HALF_WIDTH_M, EPUCK_LENS_HOUSING_HALF_HEIGHT_M
    # its sides start inside the shell (even at the housing's corners), its front stands proud of it
    back = math.sqrt(spec.body_radius_m**2 - hw**2) - EPUCK_LENS_HOUSING_PROUD_M
    front = spec.body_radius_m + EPUCK_LENS_HOUSING_PROUD_M
    _open_box(mesh, (back, cy - hw, cz - hh), (front, cy + hw, cz + hh), _HOUSING)
    lens = _circle(EPUCK_LENS_SEGMENTS, EPUCK_LENS_RADIUS_M, phase=math.pi / EPUCK_LENS_SEGMENTS)
    mesh.polygon([(front + EPUCK_DECAL_PROUD_M, cy + y, cz + z) for y, z in lens], _LENS, (1, 0, 0))

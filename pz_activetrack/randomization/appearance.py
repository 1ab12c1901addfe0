"""Domain randomisation: what varies between episodes, and the draw of one episode's look.

:func:`draw_appearance` decides the appearance of one episode from a seeded
:class:`numpy.random.Generator` (-> :class:`EpisodeAppearance`: floor texture, wall colour,
lights, robot tints, camera pose and field-of-view jitter, camera noise), within the ranges
of a :class:`RandomizationConfig`. The floor textures are drawn by
:mod:`pz_activetrack.randomization.textures`; the camera model that degrades rendered images
(:func:`~pz_activetrack.randomization.camera.degrade`) is
:mod:`pz_activetrack.randomization.camera`. It is all pure NumPy (OpenCV's libjpeg-turbo for
the JPEG codec) and knows nothing of the simulator, so that it can be tested without a
renderer and the world applies the numbers however SAPIEN wants them.

Two splits, ``"train"`` and ``"test"``, share nothing a policy could memorise: their floor
texture families are disjoint (:data:`SPLIT_TEXTURE_FAMILIES`) and so are the hues of their
floors and walls (:data:`SPLIT_HUE_RANGES_TURNS`), so a tracker trained on ``"train"`` meets
kinds of texture and colours at test time that it has never seen.

Colour ranges, and why. Hue is measured in turns (0..1, red = 0). The camera sees the target, a
saturated red e-puck (RGB 0.85, 0.08, 0.08: hue 0, saturation 0.9, value 0.85); the tracker is
pale green (0.55, 0.75, 0.55: value 0.75; both in ``pz_activetrack.sim.epuck``). No floor or wall hue
comes within 0.08 turn (29 deg) of red and floor saturation stays at most 0.6, so the target
always differs from the floor in hue and in saturation; floor value stays at most 0.75, never
brighter than either robot's body, so that a pale body never vanishes into a bright floor either
(the overview camera shows both). The two splits are also kept 0.1 turn apart around cyan
(0.45..0.55), so that no test colour is a near neighbour of a training colour.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType

import numpy as np

from .textures import (
    MAX_TEXTURE_SIZE_PX,
    MIN_TEXTURE_SIZE_PX,
    TEXTURE_FAMILIES,
    TEXTURE_GENERATORS,
    Palette,
    _as_number,
    _as_range,
    _fail,
    _is_power_of_two,
    blackbody_rgb,
)

SPLITS: tuple[str, ...] = ("train", "test")
# Train: hard-edged regular squares and anisotropic wavy stripes. Test: isotropic blobs with no
# edges, thin mortar lines on offset rows, and no texture at all (no motion cue from the floor).
SPLIT_TEXTURE_FAMILIES: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "train": ("checkers", "wood"),
    "test": ("noise", "bricks", "plain"),
})
# Half-open hue intervals [low, high) in turns; see the module docstring for the gaps.
SPLIT_HUE_RANGES_TURNS: Mapping[str, tuple[tuple[float, float], ...]] = MappingProxyType({
    "train": ((0.08, 0.45),),  # orange, yellow, green
    "test": ((0.55, 0.92),),  # azure, blue, violet, magenta
})
JPEG_QUALITY_LIMITS = (1, 95)  # libjpeg quality; above 95 the image is all but lossless: nothing degraded
MAX_CAMERA_POSITION_JITTER_M = 0.01  # the e-puck camera sits 28 mm above the floor, 30 mm forward
MAX_CAMERA_ANGLE_JITTER_RAD = math.pi / 4
MIN_LIGHT_ELEVATION_RAD = math.radians(10.0)  # the sun never grazes the floor: z stays < 0
COLOR_TEMPERATURE_LIMITS_K = (1500.0, 15000.0)  # where the blackbody fit (textures.blackbody_rgb) holds


# ---------------------------------------------------------------------------------------- config
@dataclass(frozen=True)
class RandomizationConfig:
    """What varies between episodes, and by how much. ``split=None`` (the default) turns it all
    off: the world keeps its fixed look and the camera its clean images.

    Ranges are ``(low, high)`` pairs, drawn uniformly unless a comment says otherwise.
    """

    split: str | None = None  # "train", "test" or None (no randomisation)
    # None: the split's own families (SPLIT_TEXTURE_FAMILIES). Any of TEXTURE_FAMILIES is
    # accepted, for ablations; naming the other split's families gives up the unseen-texture test.
    texture_families: tuple[str, ...] | None = None
    texture_size_px: int = 128  # side of the square floor texture; a power of two for mipmaps
    # Texture repeats per metre of floor, drawn log-uniformly (scale is multiplicative): one
    # texture covers 12.5-50 cm, so checks, planks and bricks come out 1-25 cm, around the fixed
    # world's 10 cm tiles; the camera, 28 mm up, sees the floor from 3 cm ahead.
    texture_repeat_per_m_range: tuple[float, float] = (2.0, 8.0)
    floor_saturation_range: tuple[float, float] = (0.2, 0.6)  # HSV; below the red target's 0.9
    floor_value_range: tuple[float, float] = (0.25, 0.75)  # HSV; below the pale robot parts' 0.75+
    wall_saturation_range: tuple[float, float] = (0.1, 0.6)  # HSV, hue from the split
    wall_value_range: tuple[float, float] = (0.2, 0.7)  # HSV
    # The fixed world's sun (sim/scene.py), jittered by up to light_direction_jitter_rad (uniform on a
    # spherical cap around it); the cap must stay MIN_LIGHT_ELEVATION_RAD above the horizon.
    light_base_direction: tuple[float, float, float] = (0.3, 0.2, -1.0)
    light_direction_jitter_rad: float = 0.5
    light_intensity_range: tuple[float, float] = (0.5, 1.0)  # sun RGB scale; the fixed world uses 0.75
    light_temperature_range_k: tuple[float, float] = (4000.0, 8000.0)  # warm lamp .. overcast sky
    ambient_range: tuple[float, float] = (0.25, 0.55)  # ambient scale (same tint); fixed world 0.45
    # Per-channel multiplier of each robot's body colour: small shifts of its hue and brightness
    # that keep the red target red.
    body_tint_range: tuple[float, float] = (0.85, 1.1)
    # Camera model (degrade). Pixel noise is Gaussian, per channel, fresh each step.
    noise_sigma_range: tuple[float, float] = (0.0, 6.0)  # in 0-255 units
    blur_probability: float = 0.25  # chance that an episode has motion blur
    blur_max_length_px: int = 5  # blur length drawn from 2..this, px; angle uniform
    jpeg_probability: float = 0.3  # chance that an episode's images are JPEG-compressed
    jpeg_quality_range: tuple[int, int] = (30, 90)  # libjpeg quality, ints in 1..95
    # Camera mount, per episode: uniform +- these around the nominal pose.
    camera_position_jitter_m: float = 0.003  # per axis, robot frame
    camera_yaw_jitter_rad: float = 0.05  # + = left
    camera_pitch_jitter_rad: float = 0.05  # + = down
    fov_jitter_fraction: float = 0.1  # field-of-view angle scaled by 1 +- this

    def __post_init__(self) -> None:
        cls = type(self).__name__
        if self.split is not None and self.split not in SPLITS:
            _fail(f"{cls}.split must be one of {SPLITS} or None (no randomisation), got {self.split!r}")
        if self.texture_families is not None:
            families = self.texture_families
            if isinstance(families, str) or not isinstance(families, (tuple, list)) or not families:
                _fail(f"{cls}.texture_families must be None or a non-empty tuple of {TEXTURE_FAMILIES}, "
                      f"got {families!r}")
            unknown = [f for f in families if f not in TEXTURE_FAMILIES]
            if unknown:
                _fail(f"{cls}.texture_families has unknown families {unknown!r}; valid ones are {TEXTURE_FAMILIES}")
            if len(set(families)) != len(families):
                _fail(f"{cls}.texture_families must not repeat a family, got {families!r}")
            if self.split is None:
                _fail(f"{cls}.texture_families is set but split is None (no randomisation): set split too")
            object.__setattr__(self, "texture_families", tuple(families))
        size = self.texture_size_px
        if not _is_power_of_two(size) or not MIN_TEXTURE_SIZE_PX <= size <= MAX_TEXTURE_SIZE_PX:
            _fail(f"{cls}.texture_size_px must be a power of two in [{MIN_TEXTURE_SIZE_PX}, {MAX_TEXTURE_SIZE_PX}], "
                  f"got {size!r}")
        low, _ = _as_range(self, "texture_repeat_per_m_range")
        if low <= 0:
            _fail(f"{cls}.texture_repeat_per_m_range must be positive, got {self.texture_repeat_per_m_range!r}")
        for name in ("floor_saturation_range", "floor_value_range", "wall_saturation_range", "wall_value_range"):
            _as_range(self, name, 0.0, 1.0)
        self._check_light_direction()
        _as_range(self, "light_intensity_range")
        _as_range(self, "light_temperature_range_k", *COLOR_TEMPERATURE_LIMITS_K)
        _as_range(self, "ambient_range")
        _as_range(self, "body_tint_range")
        _as_range(self, "noise_sigma_range")
        _as_number(self, "blur_probability", 0.0, 1.0)
        _as_number(self, "blur_max_length_px", 2, 64, integer=True)
        _as_number(self, "jpeg_probability", 0.0, 1.0)
        _as_range(self, "jpeg_quality_range", *JPEG_QUALITY_LIMITS, integer=True)
        _as_number(self, "camera_position_jitter_m", 0.0, MAX_CAMERA_POSITION_JITTER_M)
        _as_number(self, "camera_yaw_jitter_rad", 0.0, MAX_CAMERA_ANGLE_JITTER_RAD)
        _as_number(self, "camera_pitch_jitter_rad", 0.0, MAX_CAMERA_ANGLE_JITTER_RAD)
        _as_number(self, "fov_jitter_fraction", 0.0, 0.5)

    def _check_light_direction(self) -> None:
        cls = type(self).__name__
        d = self.light_base_direction
        try:
            d = tuple(float(c) for c in d)
        except (TypeError, ValueError):
            d = ()
        if len(d) != 3 or not all(math.isfinite(c) for c in d) or d[2] >= 0:
            _fail(f"{cls}.light_base_direction must be 3 finite numbers pointing down (z < 0), "
                  f"got {self.light_base_direction!r}")
        object.__setattr__(self, "light_base_direction", d)
        tilt = math.acos(-d[2] / math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2))  # from straight down
        room = math.pi / 2 - MIN_LIGHT_ELEVATION_RAD - tilt
        jitter = self.light_direction_jitter_rad
        if isinstance(jitter, bool) or not isinstance(jitter, (int, float)) or not 0 <= jitter <= max(room, 0.0):
            _fail(f"{cls}.light_direction_jitter_rad must be in [0, {max(room, 0.0):.3f}] so that the light "
                  f"stays {MIN_LIGHT_ELEVATION_RAD:.3f} rad above the horizon, got {jitter!r}")

    @property
    def enabled(self) -> bool:
        """Whether episodes are randomised at all."""
        return self.split is not None

    @property
    def families(self) -> tuple[str, ...]:
        """The floor texture families drawn from."""
        self._require_split()
        return self.texture_families or SPLIT_TEXTURE_FAMILIES[self.split]

    @property
    def floor_palette(self) -> Palette:
        self._require_split()
        return Palette(SPLIT_HUE_RANGES_TURNS[self.split], self.floor_saturation_range, self.floor_value_range)

    @property
    def wall_palette(self) -> Palette:
        self._require_split()
        return Palette(SPLIT_HUE_RANGES_TURNS[self.split], self.wall_saturation_range, self.wall_value_range)

    def _require_split(self) -> None:
        if self.split is None:
            _fail("RandomizationConfig.split is None: randomisation is off, there is nothing to draw")


# ------------------------------------------------------------------------------------ appearance
Triple = tuple[float, float, float]


@dataclass(frozen=True)
class EpisodeAppearance:
    """Everything that one episode's look depends on, in plain numbers (and one texture array).

    Frames: the light direction is in the world frame (z up); the camera offset is in the robot
    frame (x forward, y left, z up) and adds to the camera mount; yaw (+ = left) turns about the
    robot's z axis and pitch (+ = down) about the camera's y axis; ``fov_scale`` multiplies the
    field-of-view angle. Image angles count counter-clockwise from the image's +x (rightward) axis.
    Colours are RGB(A) floats in [0, 1] as SAPIEN's materials and lights take them; tints multiply
    a robot's base colour (clip the product at 1).
    """

    texture_family: str
    floor_texture: np.ndarray  # (H, W, 4) uint8 RGBA, tiles seamlessly; read-only
    floor_texture_repeat_per_m: float  # texture repeats per metre of floor (the UV scale)
    wall_rgba: tuple[float, float, float, float]
    light_direction: Triple  # unit vector, z < 0
    light_rgb: Triple
    ambient_rgb: Triple
    body_tints: tuple[Triple, ...]  # one RGB multiplier per robot index
    camera_offset_m: Triple
    camera_yaw_pitch_rad: tuple[float, float]
    fov_scale: float
    noise_sigma: float  # Gaussian pixel noise, 0-255 units; 0 = none
    blur_length_px: int  # motion blur line length; 0 (or 1) = none
    blur_angle_rad: float
    jpeg_quality: int | None  # None = no compression

    def __post_init__(self) -> None:
        tex = self.floor_texture
        if not (isinstance(tex, np.ndarray) and tex.dtype == np.uint8 and tex.ndim == 3 and tex.shape[2] == 4):
            _fail("EpisodeAppearance.floor_texture must be an (H, W, 4) uint8 array")
        if tex.flags.writeable:
            tex = tex.copy()
            tex.setflags(write=False)
            object.__setattr__(self, "floor_texture", tex)
        _as_number(self, "noise_sigma", 0.0, 255.0)
        _as_number(self, "blur_length_px", 0, 64, integer=True)
        if self.jpeg_quality is not None:
            _as_number(self, "jpeg_quality", *JPEG_QUALITY_LIMITS, integer=True)

    @property
    def degrades(self) -> bool:
        """Whether :func:`degrade` changes images at all."""
        return self.noise_sigma > 0 or self.blur_length_px > 1 or self.jpeg_quality is not None

    # The texture is an array: equality and hashing compare its bytes with the other fields.
    def _key(self) -> tuple:
        return tuple((f.name, getattr(self, f.name)) for f in fields(self) if f.name != "floor_texture")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, EpisodeAppearance):
            return NotImplemented
        return self._key() == other._key() and np.array_equal(self.floor_texture, other.floor_texture)

    def __hash__(self) -> int:
        return hash((self._key(), self.floor_texture.shape, self.floor_texture.tobytes()))


def _floats(values: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


def _light_direction(base: Triple, jitter_rad: float, rng: np.random.Generator) -> Triple:
    """``base`` turned by an angle drawn uniformly on the spherical cap of half-angle ``jitter_rad``."""
    axis = np.asarray(base) / np.linalg.norm(base)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    cos_angle = 1.0 - rng.random() * (1.0 - math.cos(jitter_rad))
    sin_angle = math.sqrt(max(0.0, 1.0 - cos_angle * cos_angle))
    azimuth = rng.uniform(0.0, 2.0 * math.pi)
    d = cos_angle * axis + sin_angle * (math.cos(azimuth) * e1 + math.sin(azimuth) * e2)
    return _floats(d / np.linalg.norm(d))


def draw_appearance(cfg: RandomizationConfig, rng: np.random.Generator, n_robots: int) -> EpisodeAppearance:
    """One episode's appearance, drawn from ``rng`` only (same generator state, same appearance,
    bit for bit). Raises ``ValueError`` if ``cfg.split`` is None: there is nothing to randomise."""
    if cfg.split is None:
        _fail("RandomizationConfig.split is None: randomisation is off, there is nothing to draw")
    if isinstance(n_robots, bool) or not isinstance(n_robots, int) or n_robots < 0:
        _fail(f"draw_appearance: n_robots must be an int >= 0, got {n_robots!r}")
    families = cfg.families
    family = families[int(rng.integers(0, len(families)))]
    texture = TEXTURE_GENERATORS[family](rng, cfg.texture_size_px, cfg.floor_palette)
    log_low, log_high = (math.log(r) for r in cfg.texture_repeat_per_m_range)
    repeat = math.exp(rng.uniform(log_low, log_high))
    wall = cfg.wall_palette.sample_rgb(rng, 1)[0]
    direction = _light_direction(cfg.light_base_direction, cfg.light_direction_jitter_rad, rng)
    tint = np.array(blackbody_rgb(rng.uniform(*cfg.light_temperature_range_k)))
    light = tint * rng.uniform(*cfg.light_intensity_range)
    ambient = tint * rng.uniform(*cfg.ambient_range)
    tints = rng.uniform(*cfg.body_tint_range, size=(n_robots, 3))
    offset = rng.uniform(-cfg.camera_position_jitter_m, cfg.camera_position_jitter_m, size=3)
    yaw = rng.uniform(-cfg.camera_yaw_jitter_rad, cfg.camera_yaw_jitter_rad)
    pitch = rng.uniform(-cfg.camera_pitch_jitter_rad, cfg.camera_pitch_jitter_rad)
    fov_scale = rng.uniform(1.0 - cfg.fov_jitter_fraction, 1.0 + cfg.fov_jitter_fraction)
    sigma = rng.uniform(*cfg.noise_sigma_range)
    blurred = rng.random() < cfg.blur_probability
    blur_length = int(rng.integers(2, cfg.blur_max_length_px + 1))
    blur_angle = rng.uniform(0.0, math.pi)
    compressed = rng.random() < cfg.jpeg_probability
    quality = int(rng.integers(cfg.jpeg_quality_range[0], cfg.jpeg_quality_range[1] + 1))
    return EpisodeAppearance(
        texture_family=family,
        floor_texture=texture,
        floor_texture_repeat_per_m=repeat,
        wall_rgba=(*_floats(wall), 1.0),
        light_direction=direction,
        light_rgb=_floats(light),
        ambient_rgb=_floats(ambient),
        body_tints=tuple(_floats(t) for t in tints),
        camera_offset_m=_floats(offset),
        camera_yaw_pitch_rad=(float(yaw), float(pitch)),
        fov_scale=float(fov_scale),
        noise_sigma=float(sigma),
        blur_length_px=blur_length if blurred else 0,
        blur_angle_rad=float(blur_angle) if blurred else 0.0,
        jpeg_quality=quality if compressed else None,
    )



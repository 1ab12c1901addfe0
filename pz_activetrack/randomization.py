"""Domain randomisation: what an episode looks like and how the camera degrades its images.

The module decides the appearance of one episode from a seeded :class:`numpy.random.Generator`
(:func:`draw_appearance` -> :class:`EpisodeAppearance`: floor texture, wall colour, lights,
robot tints, camera pose and field-of-view jitter, camera noise) and applies the camera model
to rendered images (:func:`degrade`). It is pure NumPy (OpenCV's libjpeg-turbo for the JPEG codec) and knows
nothing of the simulator, so that it can be tested without a renderer and the world applies
the numbers however SAPIEN wants them.

Two splits, ``"train"`` and ``"test"``, share nothing a policy could memorise: their floor
texture families are disjoint (:data:`SPLIT_TEXTURE_FAMILIES`) and so are the hues of their
floors and walls (:data:`SPLIT_HUE_RANGES_TURNS`), so a tracker trained on ``"train"`` meets
kinds of texture and colours at test time that it has never seen.

Colour ranges, and why. Hue is measured in turns (0..1, red = 0). The camera sees the target, a
saturated red e-puck (RGB 0.85, 0.08, 0.08: hue 0, saturation 0.9, value 0.85); the tracker is
pale green (0.55, 0.75, 0.55: value 0.75; both in ``pz_activetrack.epuck``). No floor or wall hue
comes within 0.08 turn (29 deg) of red and floor saturation stays at most 0.6, so the target
always differs from the floor in hue and in saturation; floor value stays at most 0.75, never
brighter than either robot's body, so that a pale body never vanishes into a bright floor either
(the overview camera shows both). The two splits are also kept 0.1 turn apart around cyan
(0.45..0.55), so that no test colour is a near neighbour of a training colour.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from statistics import NormalDist
from types import MappingProxyType
from typing import Any

import cv2
import numpy as np

from .exceptions import ConfigError

TEXTURE_FAMILIES: tuple[str, ...] = ("checkers", "wood", "noise", "plain", "bricks")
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
WOOD_HUE_BAND_TURNS = (0.05, 0.12)  # natural wood browns; wood keeps to it where the split allows
MIN_TEXTURE_SIZE_PX = 32  # the smallest texture every family can divide into whole cells
MAX_TEXTURE_SIZE_PX = 1024
JPEG_QUALITY_LIMITS = (1, 95)  # libjpeg quality; above 95 the image is all but lossless: nothing degraded
MAX_CAMERA_POSITION_JITTER_M = 0.01  # the e-puck camera sits 28 mm above the floor, 30 mm forward
MAX_CAMERA_ANGLE_JITTER_RAD = math.pi / 4
MIN_LIGHT_ELEVATION_RAD = math.radians(10.0)  # the sun never grazes the floor: z stays < 0
COLOR_TEMPERATURE_LIMITS_K = (1500.0, 15000.0)  # where the blackbody fit below holds


def _fail(message: str) -> None:
    raise ConfigError(message)


def _as_range(obj: Any, name: str, low_bound: float = 0.0, high_bound: float = math.inf,
              integer: bool = False) -> tuple[float, float]:
    """Validate a ``(low, high)`` field, store it as a tuple and return it."""
    cls = type(obj).__name__
    value = getattr(obj, name)
    kind = "ints" if integer else "numbers"
    bounds = f"[{low_bound}, {high_bound}]"
    try:
        low, high = value
    except (TypeError, ValueError):
        _fail(f"{cls}.{name} must be a (low, high) pair of {kind} in {bounds}, got {value!r}")
    for v in (low, high):
        ok_type = isinstance(v, int) if integer else isinstance(v, (int, float))
        if isinstance(v, bool) or not ok_type or not math.isfinite(v):
            _fail(f"{cls}.{name} must be a (low, high) pair of finite {kind}, got {value!r}")
        if not low_bound <= v <= high_bound:
            _fail(f"{cls}.{name} must lie in {bounds} (negative values are meaningless), got {value!r}")
    if low > high:
        _fail(f"{cls}.{name} must have low <= high, got {value!r}")
    pair = (int(low), int(high)) if integer else (float(low), float(high))
    object.__setattr__(obj, name, pair)
    return pair


def _as_number(obj: Any, name: str, low_bound: float, high_bound: float, integer: bool = False) -> float:
    cls = type(obj).__name__
    value = getattr(obj, name)
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type or not math.isfinite(value) or not low_bound <= value <= high_bound:
        kind = "an int" if integer else "a finite number"
        _fail(f"{cls}.{name} must be {kind} in [{low_bound}, {high_bound}], got {value!r}")
    return value


def _is_power_of_two(n: Any) -> bool:
    return isinstance(n, int) and not isinstance(n, bool) and n > 0 and n & (n - 1) == 0


# ---------------------------------------------------------------------------------------- colours
def hsv_to_rgb(hsv: np.ndarray) -> np.ndarray:
    """``(..., 3)`` hue (turns), saturation, value in [0, 1] -> ``(..., 3)`` RGB floats in [0, 1]."""
    hsv = np.asarray(hsv, dtype=np.float64)
    h, s, v = hsv[..., 0:1], hsv[..., 1:2], hsv[..., 2:3]
    k = (np.array([5.0, 3.0, 1.0]) + 6.0 * h) % 6.0
    return v - v * s * np.clip(np.minimum(k, 4.0 - k), 0.0, 1.0)


def blackbody_rgb(temperature_k: float) -> tuple[float, float, float]:
    """Colour of a blackbody light, max channel 1 (Tanner Helland's fit to Mitchell Charity's table)."""
    t = temperature_k / 100.0
    if t <= 66.0:
        r = 255.0
        g = 99.4708025861 * math.log(t) - 161.1195681661
        b = 0.0 if t <= 19.0 else 138.5177312231 * math.log(t - 10.0) - 305.0447927307
    else:
        r = 329.698727446 * (t - 60.0) ** -0.1332047592
        g = 288.1221695283 * (t - 60.0) ** -0.0755148492
        b = 255.0
    rgb = np.clip(np.array([r, g, b]), 1.0, 255.0)
    rgb = rgb / rgb.max()
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]))


@dataclass(frozen=True)
class Palette:
    """The colours a texture may use: hue intervals (turns) x a saturation range x a value range."""

    hue_ranges_turns: tuple[tuple[float, float], ...]
    saturation_range: tuple[float, float]
    value_range: tuple[float, float]

    def __post_init__(self) -> None:
        hues = tuple((float(lo), float(hi)) for lo, hi in self.hue_ranges_turns)
        if not hues or any(not 0.0 <= lo < hi <= 1.0 for lo, hi in hues):
            _fail(f"Palette.hue_ranges_turns must be non-empty intervals 0 <= low < high <= 1, got {hues!r}")
        object.__setattr__(self, "hue_ranges_turns", hues)
        _as_range(self, "saturation_range", 0.0, 1.0)
        _as_range(self, "value_range", 0.0, 1.0)

    def sample_hsv(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``(n, 3)`` uniform HSV draws (hue interval chosen in proportion to its width)."""
        widths = np.array([hi - lo for lo, hi in self.hue_ranges_turns])
        u = rng.random(n) * widths.sum()
        edges = np.concatenate([[0.0], np.cumsum(widths)])
        which = np.minimum(np.searchsorted(edges, u, side="right") - 1, len(widths) - 1)
        lows = np.array([lo for lo, _ in self.hue_ranges_turns])
        hue = np.minimum(lows[which] + (u - edges[which]), lows[which] + widths[which] * (1 - 1e-9))
        sat = rng.uniform(*self.saturation_range, size=n)
        val = rng.uniform(*self.value_range, size=n)
        return np.stack([hue, sat, val], axis=-1)

    def sample_rgb(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``(n, 3)`` RGB floats in [0, 1]."""
        return hsv_to_rgb(self.sample_hsv(rng, n))

    def sliced(self, saturation: tuple[float, float] = (0.0, 1.0),
               value: tuple[float, float] = (0.0, 1.0)) -> Palette:
        """The same hues with only part of the saturation and value ranges, as fractions of them
        (0 = the low end, 1 = the high end): the families draw light and dark colours from separate
        value slices so that their colours always contrast."""
        (s0, s1), (v0, v1) = self.saturation_range, self.value_range
        return Palette(self.hue_ranges_turns,
                       (s0 + saturation[0] * (s1 - s0), s0 + saturation[1] * (s1 - s0)),
                       (v0 + value[0] * (v1 - v0), v0 + value[1] * (v1 - v0)))

    def with_hues_in(self, band: tuple[float, float]) -> Palette:
        """The palette's hues inside ``band``, or the whole palette where they do not meet."""
        kept = tuple((max(lo, band[0]), min(hi, band[1])) for lo, hi in self.hue_ranges_turns
                     if max(lo, band[0]) < min(hi, band[1]))
        return Palette(kept, self.saturation_range, self.value_range) if kept else self


def _to_rgba(rgb: np.ndarray, max_value: float) -> np.ndarray:
    """Float RGB -> uint8 RGBA, opaque. Pixels brighter than ``max_value`` are scaled down as a
    whole (not clipped per channel), which keeps their hue."""
    peak = np.maximum(np.maximum(rgb[..., 0], rgb[..., 1]), rgb[..., 2])
    scale = (255.0 * max_value) / np.maximum(peak, max(max_value, 1e-9))  # 255 up to max_value, less above
    scaled = rgb * scale[..., None]
    scaled += 0.5  # round to nearest on the cast
    np.clip(scaled, 0.0, 255.0, out=scaled)
    out = np.empty(rgb.shape[:2] + (4,), np.uint8)
    out[..., :3] = scaled
    out[..., 3] = 255
    return out


# -------------------------------------------------------------------------------------- textures
# Every generator is periodic over its own size: the pattern is built on whole cells of a lattice
# that divides the texture, or from periodic functions of the pixel position, so the texture
# tiles without a seam. Each returns a ``(size_px, size_px, 4)`` uint8 RGBA array.
TextureGenerator = Callable[[np.random.Generator, int, Palette], np.ndarray]


def _check_size(size_px: int) -> None:
    if not _is_power_of_two(size_px) or not MIN_TEXTURE_SIZE_PX <= size_px <= MAX_TEXTURE_SIZE_PX:
        _fail(f"texture size_px must be a power of two in [{MIN_TEXTURE_SIZE_PX}, {MAX_TEXTURE_SIZE_PX}], "
              f"got {size_px!r}")


def checkers_texture(rng: np.random.Generator, size_px: int, palette: Palette) -> np.ndarray:
    """2, 4 or 8 checks a side in 2-4 colours: light colours on one parity, dark on the other,
    each check picking one of its parity's colours, so neighbours always contrast."""
    _check_size(size_px)
    n_colours = int(rng.integers(2, 5))
    checks = int(rng.choice((2, 4, 8)))
    light = palette.sliced(value=(0.55, 1.0)).sample_rgb(rng, (n_colours + 1) // 2)
    dark = palette.sliced(value=(0.0, 0.45)).sample_rgb(rng, n_colours // 2)
    i, j = np.indices((checks, checks))
    cells = np.where(((i + j) % 2 == 0)[..., None],
                     light[rng.integers(0, len(light), (checks, checks))],
                     dark[rng.integers(0, len(dark), (checks, checks))])
    cell_px = size_px // checks
    rgb = np.repeat(np.repeat(cells, cell_px, axis=0), cell_px, axis=1)
    return _to_rgba(rgb, palette.value_range[1])


def wood_texture(rng: np.random.Generator, size_px: int, palette: Palette) -> np.ndarray:
    """Floor boards: 4 or 8 horizontal planks, each with its own wavy growth rings (a sawtooth of
    the position across the plank, warped by low-frequency sines along it), fine grain that
    follows the rings, its own shade, a butt joint at a random place and dark seams."""
    _check_size(size_px)
    wood = palette.with_hues_in(WOOD_HUE_BAND_TURNS)
    h, s, v = wood.sliced(saturation=(0.5, 1.0), value=(0.5, 1.0)).sample_hsv(rng, 1)[0]
    light = hsv_to_rgb(np.array([h, s, v]))
    dark = hsv_to_rgb(np.array([h, min(1.0, s * 1.2), v * 0.6]))
    planks = int(rng.choice((4, 8)))  # boards at least 4 times longer than wide
    plank_px = size_px // planks
    x = np.arange(size_px) / size_px  # along the boards, one period
    y = (np.arange(size_px) % plank_px) / plank_px  # across each plank, 0..1
    plank = np.arange(size_px) // plank_px
    # integer sine frequencies along x keep the rings periodic over the texture
    k1, k2 = rng.integers(1, 3, planks), rng.integers(2, 5, planks)
    a1, a2 = rng.uniform(0.05, 0.2, planks), rng.uniform(0.01, 0.04, planks)
    p1, p2 = rng.uniform(0.0, 1.0, planks), rng.uniform(0.0, 1.0, planks)
    rings_per_plank = rng.uniform(2.0, 5.0, planks)
    offset = rng.uniform(0.0, 1.0, planks)
    warp = (a1[:, None] * np.sin(2 * np.pi * (k1[:, None] * x[None] + p1[:, None]))
            + a2[:, None] * np.sin(2 * np.pi * (k2[:, None] * x[None] + p2[:, None])))[plank]  # per plank
    t = rings_per_plank[plank, None] * (y[:, None] + warp) + offset[plank, None]
    late = np.mod(t, 1.0) ** 4  # slow early wood, abrupt dark late-wood edge
    # grain: lines about 2 px apart across the plank, bent with the rings
    grain_table = rng.uniform(-1.0, 1.0, 509)  # prime length: no visible repeat within a plank
    along_rings = (t / rings_per_plank[plank, None]) * (plank_px / 2.0)
    grain = grain_table[np.floor(along_rings).astype(np.int64) % grain_table.size]
    shade = 1.0 + 0.06 * grain + 0.03 * rng.standard_normal((size_px, size_px))
    shade *= rng.uniform(0.8, 1.0, planks)[plank, None]
    rgb = (light + (dark - light) * late[..., None]) * shade[..., None]
    seam = np.zeros((size_px, size_px), bool)
    seam[np.arange(size_px) % plank_px == 0, :] = True
    joint = rng.integers(0, size_px, planks)
    seam[np.arange(size_px), joint[plank]] = True
    rgb[seam] *= 0.45
    return _to_rgba(rgb, palette.value_range[1])


@functools.lru_cache(maxsize=32)
def _periodic_interpolation(size_px: int, cells: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each of ``size_px`` pixels, the two lattice cells around it on a periodic lattice of
    ``cells`` and the smoothstep weight of the second: the noise wraps from the last cell to the first."""
    u = np.arange(size_px) * cells / size_px
    i0 = np.floor(u).astype(np.int64)
    f = u - i0
    f = f * f * (3.0 - 2.0 * f)
    for a in (i0, f):
        a.setflags(write=False)
    return i0 % cells, (i0 + 1) % cells, f


def _upsample(lattice: np.ndarray, size_px: int) -> np.ndarray:
    """Smooth periodic interpolation of a square lattice to ``size_px`` pixels a side, one axis at a
    time with gathers (no BLAS call: tiny matrix products are slow with a threaded BLAS on busy cores)."""
    i0, i1, f = _periodic_interpolation(size_px, lattice.shape[0])
    rows = lattice[i0] + (lattice[i1] - lattice[i0]) * f[:, None]
    return rows[:, i0] + (rows[:, i1] - rows[:, i0]) * f[None, :]


def _fractal_noise(rng: np.random.Generator, size_px: int, base_cells: int, octaves: int) -> np.ndarray:
    """Periodic fractal value noise in [0, 1] (stretched to the full range)."""
    total = np.zeros((size_px, size_px))
    amplitude = 1.0
    cells = base_cells
    for _ in range(octaves):
        n = min(cells, size_px)
        total += amplitude * _upsample(rng.random((n, n)), size_px)
        amplitude *= 0.5
        cells *= 2
    low, high = total.min(), total.max()
    return (total - low) / max(high - low, 1e-9)


def noise_texture(rng: np.random.Generator, size_px: int, palette: Palette) -> np.ndarray:
    """Cloudy blotches: fractal value noise (4-5 octaves on a periodic lattice) mapped onto a ramp
    from a dark to a light palette colour, with a third colour blended in by a second noise."""
    _check_size(size_px)
    base = int(rng.choice((2, 4)))
    octaves = int(rng.integers(4, 6))
    n = _fractal_noise(rng, size_px, base, octaves)
    mix = _fractal_noise(rng, size_px, base, 2)
    dark = palette.sliced(value=(0.0, 0.4)).sample_rgb(rng, 1)[0]
    light, other = palette.sliced(value=(0.6, 1.0)).sample_rgb(rng, 2)
    top = light + (other - light) * mix[..., None]
    rgb = dark + (top - dark) * n[..., None]
    return _to_rgba(rgb, palette.value_range[1])


def plain_texture(rng: np.random.Generator, size_px: int, palette: Palette) -> np.ndarray:
    """One colour with a slight (2 %) independent variation per pixel, like a painted floor."""
    _check_size(size_px)
    colour = palette.sample_rgb(rng, 1)[0]
    shade = 1.0 + 0.02 * rng.standard_normal((size_px, size_px, 1))
    return _to_rgba(colour * shade, palette.value_range[1])


def bricks_texture(rng: np.random.Generator, size_px: int, palette: Palette) -> np.ndarray:
    """Running bond: 4, 8 or 16 rows of 2:1 bricks, alternate rows offset by half a brick, each
    brick its own shade of 1-2 palette colours, with light or dark mortar lines of the same hue."""
    _check_size(size_px)
    rows = int(rng.choice((4, 8, 16)))
    cols = rows // 2
    row_px, col_px = size_px // rows, size_px // cols
    colours = palette.sliced(value=(0.3, 1.0)).sample_hsv(rng, int(rng.integers(1, 3)))
    y, x = np.indices((size_px, size_px))
    row = y // row_px
    xs = x + (row % 2) * (col_px // 2)  # rows is even, so the offset pattern is periodic too
    brick = row * cols + (xs // col_px) % cols
    n_bricks = rows * cols
    brick_hsv = colours[rng.integers(0, len(colours), n_bricks)]
    brick_hsv[:, 2] *= rng.uniform(0.75, 1.0, n_bricks)
    rgb = hsv_to_rgb(brick_hsv)[brick] * (1.0 + 0.05 * rng.standard_normal((size_px, size_px, 1)))
    mortar_px = max(1, round(row_px * 0.12))
    mortar = (y % row_px < mortar_px) | (xs % col_px < mortar_px)
    v0, v1 = palette.value_range
    mortar_value = v1 if rng.random() < 0.5 else 0.5 * v0
    rgb[mortar] = hsv_to_rgb(np.array([colours[0, 0], 0.25 * colours[0, 1], mortar_value]))
    return _to_rgba(rgb, v1)


TEXTURE_GENERATORS: Mapping[str, TextureGenerator] = MappingProxyType({
    "checkers": checkers_texture,
    "wood": wood_texture,
    "noise": noise_texture,
    "plain": plain_texture,
    "bricks": bricks_texture,
})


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
    # The fixed world's sun (world.py), jittered by up to light_direction_jitter_rad (uniform on a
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


# ---------------------------------------------------------------------------------- camera model
@functools.lru_cache(maxsize=256)
def _blur_taps(length_px: int, angle_rad: float) -> tuple[tuple[int, int, int], ...]:
    """The line kernel as whole-pixel shifts ``(dy, dx, count)``: ``length_px`` samples one pixel
    apart along the line, rounded to pixels; ``count`` samples fell on that shift."""
    t = np.arange(length_px) - (length_px - 1) / 2.0
    dx = np.floor(t * math.cos(angle_rad) + 0.5).astype(int)
    dy = np.floor(-t * math.sin(angle_rad) + 0.5).astype(int)  # image y points down
    shifts, counts = np.unique(np.stack([dy, dx], axis=1), axis=0, return_counts=True)
    return tuple((int(a), int(b), int(c)) for (a, b), c in zip(shifts, counts, strict=True))


def _motion_blur(image: np.ndarray, length_px: int, angle_rad: float) -> np.ndarray:
    """Mean of the image shifted along the line (edges repeated), as float32. The shifted uint8
    images are summed as integers (at most 255 x 64 fits 16 bits), which float32 holds exactly,
    so the mean is the same as summing in float32, at less than half the cost."""
    taps = _blur_taps(length_px, angle_rad)
    pad = max(max(abs(dy), abs(dx)) for dy, dx, _ in taps)
    padded = cv2.copyMakeBorder(image, pad, pad, pad, pad, cv2.BORDER_REPLICATE).astype(np.uint16)
    h, w = image.shape[:2]
    total = np.zeros(image.shape, np.uint16)
    for dy, dx, count in taps:
        window = padded[pad + dy: pad + dy + h, pad + dx: pad + dx + w]
        total += window if count == 1 else np.uint16(count) * window
    out = total.astype(np.float32)
    out *= np.float32(1.0 / length_px)
    return out


@functools.cache
def _gaussian_table() -> np.ndarray:
    """The 65536 quantiles of the standard normal at (i + 0.5) / 65536, scaled to unit variance:
    indexed by 16 uniform random bits it draws Gaussian noise (tails cut at 4.3 sigma) five times
    faster than ``Generator.standard_normal``, which costs ~0.1 ms per 64 x 64 x 3 image."""
    inv_cdf = NormalDist().inv_cdf
    n = 1 << 16
    table = np.array([inv_cdf((i + 0.5) / n) for i in range(n)])
    table = (table / table.std()).astype(np.float32)
    table.setflags(write=False)
    return table


def _random_bits16(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """16 uniform random bits per element. On a PCG64 generator (the world's), its 64-bit
    outputs cut into four 16-bit words, low word first: the values and the generator state of
    ``rng.integers(0, 2**16, shape, dtype=np.uint16)`` (whenever no half-used 32-bit draw is
    pending, as after any whole-array draw), at a third of its cost; else those draws."""
    count = math.prod(shape)
    if isinstance(rng.bit_generator, np.random.PCG64) and count % 4 == 0:
        return rng.bit_generator.random_raw(count // 4).astype("<u8", copy=False).view("<u2").reshape(shape)
    return rng.integers(0, 1 << 16, shape, dtype=np.uint16)


def _jpeg(image: np.ndarray, quality: int) -> np.ndarray:
    """Encode an RGB uint8 image as a baseline JPEG (4:2:0, libjpeg's quality scaling) and
    decode it again. OpenCV's codec writes the same bytes as Pillow's and decodes them to the
    same pixels (both libjpeg-turbo, integer DCT, smooth upsampling), at about a third of
    Pillow's cost per 64 x 64 frame, whose file objects and plugin lookup dominate."""
    ok, encoded = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), (cv2.IMWRITE_JPEG_QUALITY, quality))
    if not ok:
        raise RuntimeError(f"OpenCV could not JPEG-encode a {image.shape} image")
    return cv2.imdecode(encoded, cv2.IMREAD_COLOR_RGB | cv2.IMREAD_IGNORE_ORIENTATION)


def camera_noise(appearance: EpisodeAppearance, shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray | None:
    """The Gaussian pixel noise :func:`degrade` adds to one frame of ``shape`` (float32, already
    times the episode's sigma), drawn from ``rng``; None (no draw) when the episode adds none.
    It does not depend on the image, so a caller may draw it while the frame renders and hand
    it to :func:`degrade`: the same draw and the same pixels as letting ``degrade`` draw."""
    if appearance.noise_sigma <= 0:
        return None
    noise = _gaussian_table().take(_random_bits16(rng, shape))
    noise *= np.float32(appearance.noise_sigma)
    return noise


def degrade(image: np.ndarray, appearance: EpisodeAppearance, rng: np.random.Generator | None = None,
            noise: np.ndarray | None = None) -> np.ndarray:
    """The camera model on an ``(H, W, 3)`` uint8 image: motion blur along the episode's line,
    then Gaussian noise drawn fresh from ``rng`` (independent per pixel and channel; 16 random
    bits per value, :func:`_random_bits16`, through an inverse-CDF table, :func:`_gaussian_table`),
    then JPEG encoding and decoding. ``noise``, from :func:`camera_noise`, is that noise drawn
    ahead (it is consumed: degrade adds the image into it); then ``rng`` is not used. Returns a
    new uint8 image of the same shape, or ``image`` itself (no copy, no draw from ``rng``) when
    the episode degrades nothing."""
    if not appearance.degrades:
        return image
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        _fail(f"degrade: image must be an (H, W, 3) uint8 array, got {image.dtype} {image.shape}")
    if appearance.noise_sigma > 0 and noise is None:
        if rng is None:
            _fail("degrade: this episode adds pixel noise; pass rng, or noise from camera_noise()")
        noise = camera_noise(appearance, image.shape, rng)
    if noise is not None and noise.shape != image.shape:
        _fail(f"degrade: noise of shape {noise.shape} for an image of shape {image.shape}")
    work: np.ndarray | None = None
    if appearance.blur_length_px > 1:
        work = _motion_blur(image, appearance.blur_length_px, appearance.blur_angle_rad)
    if noise is not None:
        noise += image if work is None else work
        work = noise
    out = image
    if work is not None:
        work += 0.5  # round to nearest on the cast below
        np.clip(work, 0.0, 255.0, out=work)
        out = work.astype(np.uint8)
    if appearance.jpeg_quality is not None:
        out = _jpeg(out, appearance.jpeg_quality)
    return out

"""Floor textures for domain randomisation: colours, palettes and the texture families.

Five families (:data:`TEXTURE_FAMILIES`: checkers, wood, noise, plain, bricks), each a
seeded generator (:data:`TEXTURE_GENERATORS`) that draws a seamless RGBA texture in the
colours of a :class:`Palette` (hue intervals x saturation x value). Which families and
hues each split uses is :mod:`pz_activetrack.randomization.appearance`'s. Pure NumPy.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from ..exceptions import ConfigError

TEXTURE_FAMILIES: tuple[str, ...] = ("checkers", "wood", "noise", "plain", "bricks")
WOOD_HUE_BAND_TURNS = (0.05, 0.12)  # natural wood browns; wood keeps to it where the split allows
MIN_TEXTURE_SIZE_PX = 32  # the smallest texture every family can divide into whole cells
MAX_TEXTURE_SIZE_PX = 1024


# Validation of config fields, shared by the modules of pz_activetrack.randomization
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


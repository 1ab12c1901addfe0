"""Domain randomisation (pz_activetrack.randomization): pure NumPy, no simulator."""

from __future__ import annotations

import dataclasses
import io
import math

import numpy as np
import pytest
from PIL import Image

from pz_activetrack.randomization.appearance import (
    SPLIT_HUE_RANGES_TURNS,
    SPLIT_TEXTURE_FAMILIES,
    SPLITS,
    EpisodeAppearance,
    RandomizationConfig,
    draw_appearance,
)
from pz_activetrack.randomization.camera import _blur_taps, _motion_blur, _random_bits16, camera_noise, degrade
from pz_activetrack.randomization.textures import TEXTURE_FAMILIES, TEXTURE_GENERATORS

pytestmark = pytest.mark.fast

N_DRAWS = 200
HUE_TOLERANCE_TURNS = 0.01  # 8-bit rounding moves the hue of a pale pixel by about this much


def _appearance(split: str = "train", seed: int = 0, **changes) -> EpisodeAppearance:
    app = draw_appearance(RandomizationConfig(split=split), np.random.default_rng(seed), n_robots=2)
    return dataclasses.replace(app, **changes)


def _clean(**changes) -> EpisodeAppearance:
    """An appearance whose camera degrades nothing, with ``changes`` on top."""
    return _appearance(**{"noise_sigma": 0.0, "blur_length_px": 0, "blur_angle_rad": 0.0, "jpeg_quality": None,
                          **changes})


def _hue_and_chroma(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel HSV hue (turns) and chroma (max - min channel, 0..1) of uint8 RGB(A)."""
    x = rgb[..., :3].astype(np.float64) / 255.0
    r, g, b = x[..., 0], x[..., 1], x[..., 2]
    mx, mn = x.max(-1), x.min(-1)
    chroma = mx - mn
    c = np.where(chroma > 0, chroma, 1.0)
    hue = np.where(mx == r, ((g - b) / c) % 6.0, np.where(mx == g, (b - r) / c + 2.0, (r - g) / c + 4.0)) / 6.0
    return hue, chroma


def _mean_hue(hue: np.ndarray, chroma: np.ndarray) -> float:
    """Chroma-weighted circular mean hue, turns in [0, 1)."""
    angle = 2 * np.pi * hue
    return float(np.arctan2((chroma * np.sin(angle)).sum(), (chroma * np.cos(angle)).sum()) / (2 * np.pi) % 1.0)


def _in_ranges(hue, ranges, tol: float = 0.0):
    hue = np.asarray(hue)
    return np.any([(hue >= lo - tol) & (hue < hi + tol) for lo, hi in ranges], axis=0)


def _seam_excess(texture: np.ndarray, axis: int) -> float:
    """Wrap-around difference across ``axis`` (mean over the edge of |last - first|) over the
    largest interior neighbour difference (mean over a line of pixels), as 1.5 x max + 1 level:
    <= 1 where the edge looks like an interior line, well above where the texture has a seam."""
    x = texture[..., :3].astype(np.float64)
    if axis == 0:
        x = x.transpose(1, 0, 2)
    interior = np.abs(np.diff(x, axis=1)).mean(axis=(0, 2))
    wrap = np.abs(x[:, 0] - x[:, -1]).mean()
    return float(wrap / (1.5 * interior.max() + 1.0))


# ------------------------------------------------------------------------------------- drawing
def test_same_seed_same_appearance_bit_for_bit():
    cfg = RandomizationConfig(split="test")
    a = draw_appearance(cfg, np.random.default_rng(7), n_robots=2)
    np.random.seed(1)  # the global generator plays no part
    b = draw_appearance(cfg, np.random.default_rng(7), n_robots=2)
    assert a == b and hash(a) == hash(b)
    assert a.floor_texture.tobytes() == b.floor_texture.tobytes()
    assert not a.floor_texture.flags.writeable


def test_different_seeds_differ():
    cfg = RandomizationConfig(split="train")
    apps = [draw_appearance(cfg, np.random.default_rng(s), n_robots=2) for s in range(10)]
    assert len({a.floor_texture.tobytes() for a in apps}) == 10
    assert len({a.light_direction for a in apps}) == 10
    assert len({a.wall_rgba for a in apps}) == 10


@pytest.mark.parametrize("split", SPLITS)
def test_splits_draw_only_their_families_and_hues(split):
    cfg = RandomizationConfig(split=split)
    ranges = SPLIT_HUE_RANGES_TURNS[split]
    rng = np.random.default_rng(123)
    families = []
    for _ in range(N_DRAWS):
        app = draw_appearance(cfg, rng, n_robots=2)
        families.append(app.texture_family)
        hue, chroma = _hue_and_chroma(app.floor_texture)
        mean = _mean_hue(hue, chroma)
        assert _in_ranges(mean, ranges, HUE_TOLERANCE_TURNS), (app.texture_family, mean)
        coloured = chroma > 0.05
        assert _in_ranges(hue[coloured], ranges, HUE_TOLERANCE_TURNS).mean() > 0.99, app.texture_family
        wall_hue = _mean_hue(*_hue_and_chroma((np.array(app.wall_rgba[:3]) * 255).round().astype(np.uint8)))
        assert _in_ranges(wall_hue, ranges, HUE_TOLERANCE_TURNS)
        # floors stay darker than the pale robot parts (value cap, per pixel)
        assert app.floor_texture[..., :3].max() <= round(cfg.floor_value_range[1] * 255)
    assert set(families) == set(SPLIT_TEXTURE_FAMILIES[split])  # only its own, and all of them


def test_split_families_and_hues_are_disjoint():
    train, test = (set(SPLIT_TEXTURE_FAMILIES[s]) for s in SPLITS)
    assert not train & test and train | test <= set(TEXTURE_FAMILIES)
    hues = np.linspace(0, 1, 1001, endpoint=False)
    assert not np.any(_in_ranges(hues, SPLIT_HUE_RANGES_TURNS["train"])
                      & _in_ranges(hues, SPLIT_HUE_RANGES_TURNS["test"]))


def test_family_override_keeps_the_split_colours():
    cfg = RandomizationConfig(split="test", texture_families=["wood"])
    assert cfg.texture_families == ("wood",)
    app = draw_appearance(cfg, np.random.default_rng(3), n_robots=1)
    assert app.texture_family == "wood"
    assert _in_ranges(_mean_hue(*_hue_and_chroma(app.floor_texture)), SPLIT_HUE_RANGES_TURNS["test"],
                      HUE_TOLERANCE_TURNS)


def test_drawn_values_stay_in_their_ranges():
    cfg = RandomizationConfig(split="train")
    base = np.array(cfg.light_base_direction) / np.linalg.norm(cfg.light_base_direction)
    rng = np.random.default_rng(5)
    for _ in range(N_DRAWS):
        app = draw_appearance(cfg, rng, n_robots=3)
        d = np.array(app.light_direction)
        assert math.isclose(np.linalg.norm(d), 1.0, rel_tol=1e-9) and d[2] < 0
        assert math.acos(min(1.0, float(d @ base))) <= cfg.light_direction_jitter_rad + 1e-9
        assert len(app.body_tints) == 3
        assert all(cfg.body_tint_range[0] <= c <= cfg.body_tint_range[1] for t in app.body_tints for c in t)
        assert max(map(abs, app.camera_offset_m)) <= cfg.camera_position_jitter_m
        assert abs(app.camera_yaw_pitch_rad[0]) <= cfg.camera_yaw_jitter_rad
        assert abs(app.camera_yaw_pitch_rad[1]) <= cfg.camera_pitch_jitter_rad
        assert abs(app.fov_scale - 1) <= cfg.fov_jitter_fraction
        assert cfg.texture_repeat_per_m_range[0] <= app.floor_texture_repeat_per_m <= cfg.texture_repeat_per_m_range[1]
        assert cfg.noise_sigma_range[0] <= app.noise_sigma <= cfg.noise_sigma_range[1]
        assert app.blur_length_px == 0 or 2 <= app.blur_length_px <= cfg.blur_max_length_px
        q = app.jpeg_quality
        assert q is None or cfg.jpeg_quality_range[0] <= q <= cfg.jpeg_quality_range[1]
        assert app.floor_texture.shape == (cfg.texture_size_px, cfg.texture_size_px, 4)


def test_randomisation_is_off_by_default():
    cfg = RandomizationConfig()
    assert not cfg.enabled
    with pytest.raises(ValueError, match="split is None"):
        draw_appearance(cfg, np.random.default_rng(0), n_robots=2)


# ------------------------------------------------------------------------------------ textures
@pytest.mark.parametrize("family", TEXTURE_FAMILIES)
def test_every_family_tiles_seamlessly(family):
    palette = RandomizationConfig(split="train").floor_palette
    for seed in range(10):
        texture = TEXTURE_GENERATORS[family](np.random.default_rng(seed), 128, palette)
        assert texture.shape == (128, 128, 4) and texture.dtype == np.uint8
        assert (texture[..., 3] == 255).all()
        for axis in (0, 1):
            assert _seam_excess(texture, axis) <= 1.0, (family, seed, axis)


def test_seam_measure_catches_seams():
    """The tileability measure above rejects textures that do not tile."""
    palette = RandomizationConfig(split="test").floor_palette
    cropped = TEXTURE_GENERATORS["noise"](np.random.default_rng(0), 128, palette)[:96, :96]
    assert min(_seam_excess(cropped, axis) for axis in (0, 1)) > 2.0
    ramp = TEXTURE_GENERATORS["plain"](np.random.default_rng(0), 128, palette).astype(np.int64)
    ramp[..., :3] += np.arange(128)[None, :, None] // 6  # a 21-level lighting gradient across
    assert _seam_excess(ramp, axis=1) > 2.0


def test_texture_size_must_be_a_power_of_two():
    palette = RandomizationConfig(split="train").floor_palette
    with pytest.raises(ValueError, match="power of two"):
        TEXTURE_GENERATORS["bricks"](np.random.default_rng(0), 100, palette)


# ------------------------------------------------------------------------------ configuration
@pytest.mark.parametrize("changes, field, also", [
    ({"split": "validation"}, "split", "'train'"),
    ({"split": "train", "texture_families": ("tiles",)}, "texture_families", "'checkers'"),
    ({"split": "train", "texture_families": ("wood", "wood")}, "texture_families", "repeat"),
    ({"split": "train", "texture_families": ()}, "texture_families", "non-empty"),
    ({"texture_families": ("wood",)}, "texture_families", "split"),
    ({"noise_sigma_range": (-1.0, 2.0)}, "noise_sigma_range", "negative"),
    ({"noise_sigma_range": (5.0, 2.0)}, "noise_sigma_range", "low <= high"),
    ({"body_tint_range": (1.1, 0.9)}, "body_tint_range", "low <= high"),
    ({"floor_value_range": (0.2, 1.5)}, "floor_value_range", "[0.0, 1.0]"),
    ({"light_intensity_range": (0.5,)}, "light_intensity_range", "(low, high)"),
    ({"jpeg_quality_range": (0, 50)}, "jpeg_quality_range", "[1, 95]"),
    ({"jpeg_quality_range": (30.5, 50)}, "jpeg_quality_range", "ints"),
    ({"blur_probability": 1.5}, "blur_probability", "[0.0, 1.0]"),
    ({"blur_max_length_px": 1}, "blur_max_length_px", "an int"),
    ({"texture_size_px": 100}, "texture_size_px", "power of two"),
    ({"texture_repeat_per_m_range": (0.0, 2.0)}, "texture_repeat_per_m_range", "positive"),
    ({"light_direction_jitter_rad": 1.5}, "light_direction_jitter_rad", "horizon"),
    ({"light_base_direction": (0.0, 0.0, 1.0)}, "light_base_direction", "z < 0"),
    ({"camera_position_jitter_m": 0.05}, "camera_position_jitter_m", "[0.0, 0.01]"),
    ({"fov_jitter_fraction": -0.1}, "fov_jitter_fraction", "[0.0, 0.5]"),
])
def test_invalid_configs_name_the_field(changes, field, also):
    with pytest.raises(ValueError) as info:
        RandomizationConfig(**changes)
    message = str(info.value)
    assert f"RandomizationConfig.{field}" in message and also in message, message


def test_config_is_frozen_and_normalised():
    cfg = RandomizationConfig(split="train", noise_sigma_range=[1, 2], jpeg_quality_range=[40, 60])
    assert cfg.noise_sigma_range == (1.0, 2.0) and isinstance(cfg.noise_sigma_range[0], float)
    assert cfg.jpeg_quality_range == (40, 60)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.split = "test"


# ------------------------------------------------------------------------------- camera model
def _grey(level: int = 128) -> np.ndarray:
    return np.full((64, 64, 3), level, np.uint8)


def test_degrade_is_the_identity_when_off():
    image = np.random.default_rng(0).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    rng = np.random.default_rng(1)
    state = rng.bit_generator.state
    app = _clean()
    assert not app.degrades
    assert degrade(image, app, rng) is image
    assert rng.bit_generator.state == state


def test_noise_changes_pixels_fresh_every_call():
    image = _grey()
    rng = np.random.default_rng(2)
    app = _clean(noise_sigma=4.0)
    a, b = degrade(image, app, rng), degrade(image, app, rng)
    assert a.dtype == np.uint8 and a.shape == image.shape and a.flags.writeable
    assert (a != image).mean() > 0.5 and (a != b).mean() > 0.5
    assert (image == 128).all()  # the input is left alone


@pytest.mark.parametrize("sigma", [2.0, 8.0])
def test_noise_has_the_configured_sigma(sigma):
    image = _grey()
    out = degrade(image, _clean(noise_sigma=sigma), np.random.default_rng(3))
    diff = out.astype(np.float64) - image
    expected = math.sqrt(sigma ** 2 + 1 / 12)  # plus 8-bit rounding
    assert abs(diff.std() - expected) < 0.04 * expected  # 12288 samples: std known to ~0.7 %
    assert abs(diff.mean()) < 0.1 * sigma  # rounding is unbiased


def test_noise_is_gaussian():
    """68 % of the values within one sigma and 95.5 % within two, as a normal distribution has
    (one uniform with the same sigma: 58 % and 100 %)."""
    image = _grey()
    diff = degrade(image, _clean(noise_sigma=20.0), np.random.default_rng(6)).astype(np.float64) - image
    for k, tolerance in ((1, 0.015), (2, 0.01)):  # standard errors 0.004 and 0.002
        within = (np.abs(diff) <= 20 * k).mean()
        assert abs(within - math.erf((20 * k + 0.5) / 20 / math.sqrt(2))) < tolerance, k


def test_blur_follows_its_angle_and_keeps_flat_images():
    stripes = np.repeat((np.arange(64) % 8 < 4)[:, None] * 200 + 20, 64, axis=1).astype(np.uint8)
    stripes = np.repeat(stripes[..., None], 3, axis=2)  # horizontal stripes: rows are constant
    rng = np.random.default_rng(4)
    along = degrade(stripes, _clean(blur_length_px=5, blur_angle_rad=0.0), rng)
    across = degrade(stripes, _clean(blur_length_px=5, blur_angle_rad=math.pi / 2), rng)
    assert np.array_equal(along, stripes)  # blurring along the stripes changes nothing
    assert np.abs(across.astype(int) - stripes).mean() > 30
    flat = _grey(77)
    assert np.array_equal(degrade(flat, _clean(blur_length_px=7, blur_angle_rad=0.7), rng), flat)


def test_jpeg_changes_a_checkerboard_without_drawing():
    y, x = np.indices((64, 64))
    board = np.repeat((((y // 5 + x // 5) % 2) * 255).astype(np.uint8)[..., None], 3, axis=2)
    rng = np.random.default_rng(5)
    state = rng.bit_generator.state
    out = degrade(board, _clean(jpeg_quality=30), rng)
    assert out.dtype == np.uint8 and out.shape == board.shape
    assert (out != board).mean() > 0.1
    assert rng.bit_generator.state == state  # JPEG is deterministic


def test_jpeg_matches_pillows_round_trip():
    """The camera model's JPEG (OpenCV's codec) gives the pixels of Pillow's encode and
    decode, so that either library's round trip makes the same episodes."""
    rng = np.random.default_rng(6)
    y, x = np.indices((64, 64))
    for i in range(40):
        if i % 2:
            image = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
        else:  # smooth: a gradient with a few hard edges, like a rendered floor
            image = np.stack([(x * 4 + i) % 256, (y * 3) % 256, ((x + y) // 9) * 20 % 256], axis=2).astype(np.uint8)
        quality = int(rng.integers(1, 96))
        buffer = io.BytesIO()
        Image.fromarray(image).save(buffer, format="JPEG", quality=quality)
        buffer.seek(0)
        with Image.open(buffer) as decoded:
            pillow = np.array(decoded.convert("RGB"))
        assert np.array_equal(degrade(image, _clean(jpeg_quality=quality), rng), pillow), quality


def test_noise_bits_are_the_generators_16_bit_draws():
    """The camera noise's random bits equal NumPy's uint16 draws from the same PCG64 state,
    and leave the generator where those draws leave it."""
    for seed in range(5):
        fast, reference = np.random.default_rng([seed, 1]), np.random.default_rng([seed, 1])
        for shape in ((64, 64, 3), (8, 6, 3)):
            assert np.array_equal(_random_bits16(fast, shape),
                                  reference.integers(0, 1 << 16, shape, dtype=np.uint16))
        assert fast.random() == reference.random()
    odd = np.random.default_rng(0)  # a count that is no multiple of 4: NumPy's own draws
    assert np.array_equal(_random_bits16(odd, (5, 3)),
                          np.random.default_rng(0).integers(0, 1 << 16, (5, 3), dtype=np.uint16))


def test_noise_drawn_ahead_degrades_like_noise_drawn_inside():
    """The world draws a frame's noise while it renders (camera_noise) and hands it to degrade:
    the same pixels, and the generator left in the same state, as degrade drawing it."""
    image = np.random.default_rng(4).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    app = _appearance(noise_sigma=6.0, blur_length_px=5, blur_angle_rad=0.4, jpeg_quality=40)
    inside, ahead = np.random.default_rng(5), np.random.default_rng(5)
    for _ in range(3):
        expected = degrade(image, app, inside)
        assert np.array_equal(degrade(image, app, noise=camera_noise(app, image.shape, ahead)), expected)
    assert inside.bit_generator.state == ahead.bit_generator.state
    assert camera_noise(_clean(), image.shape, ahead) is None


@pytest.mark.parametrize("length", [2, 3, 5, 9, 64])
def test_motion_blur_is_the_float32_mean_of_the_shifted_images(length):
    image = np.random.default_rng(length).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    for angle in (0.0, 0.7, math.pi / 2, 2.9):
        taps = _blur_taps(length, angle)
        pad = max(max(abs(dy), abs(dx)) for dy, dx, _ in taps)
        padded = np.pad(image, ((pad, pad), (pad, pad), (0, 0)), mode="edge").astype(np.float32)
        mean = np.zeros(image.shape, np.float32)
        for dy, dx, count in taps:
            mean += np.float32(count) * padded[pad + dy: pad + dy + 64, pad + dx: pad + dx + 64]
        mean *= np.float32(1.0 / length)
        assert np.array_equal(_motion_blur(image, length, angle), mean), angle


def test_degrade_needs_a_source_of_noise():
    image = _grey()
    with pytest.raises(ValueError, match="camera_noise"):
        degrade(image, _clean(noise_sigma=1.0))
    with pytest.raises(ValueError, match="shape"):
        degrade(image, _clean(noise_sigma=1.0), noise=np.zeros((8, 8, 3), np.float32))


def test_degrade_rejects_other_images():
    with pytest.raises(ValueError, match="uint8"):
        degrade(np.zeros((64, 64, 3)), _clean(noise_sigma=1.0), np.random.default_rng(0))

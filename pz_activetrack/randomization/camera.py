"""The camera model of domain randomisation: motion blur, pixel noise and JPEG compression
of rendered images, as an episode's :class:`~pz_activetrack.randomization.appearance.EpisodeAppearance`
says (:func:`degrade`, :func:`camera_noise`). Pure NumPy, with OpenCV's libjpeg-turbo for
the JPEG codec.
"""

from __future__ import annotations

import functools
import math
from statistics import NormalDist

import cv2
import numpy as np

from .appearance import EpisodeAppearance
from .textures import _fail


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

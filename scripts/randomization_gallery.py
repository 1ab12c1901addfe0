"""Pictures of the domain randomisation, for a person to judge (no simulator needed).

Writes to ``docs/assets/randomization/`` (or ``--out``):

* ``floors.png``: the floor textures of 12 train and 12 test episodes (seeds 0-11, families
  taken in turn), each cell the texture tiled 2 x 2 at half size, so that seams would show;
* ``camera.png``: 64 x 64 tracker views of 4 episodes per split (the first from seed 100 on
  with noise only, with blur, with JPEG, with both), clean and through :func:`degrade`, of a floor and a red
  target 0.2 m ahead, ray-cast here in NumPy from the episode's appearance (camera pitch and
  field of view, floor texture and its scale, lights, target tint). A sketch of what the
  camera model does, not the renderer's picture.

Run from the repository root: ``python scripts/randomization_gallery.py``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from pz_activetrack.randomization.appearance import EpisodeAppearance, RandomizationConfig, draw_appearance
from pz_activetrack.randomization.camera import degrade

OUT_DIR = Path(__file__).resolve().parents[1] / "docs" / "assets" / "randomization"
N_PER_SPLIT = 12
COLUMNS = 6
CELL_PX = 128
LABEL_PX = 14
GAP_PX = 4
CAMERA_SIZE_PX = 64
CAMERA_SCALE = 3  # views are enlarged (nearest neighbour) to be seen
CAMERA_HEIGHT_M = 0.028  # e-puck camera above the floor
CAMERA_FOV_X_RAD = 0.84  # e-puck camera
TARGET_DISTANCE_M = 0.2
TARGET_RADIUS_M = 0.037
TARGET_HEIGHT_M = 0.045
TARGET_RGB = np.array([0.85, 0.08, 0.08])  # the target e-puck's body colour (epuck.py)


def _label(draw: ImageDraw.ImageDraw, xy: tuple[int, int], text: str) -> None:
    draw.text(xy, text, fill=(230, 230, 230))


def floors_sheet() -> Image.Image:
    """Episodes of seeds 0-11 per split, the family cycled through the split's own (so that each
    shows up) instead of drawn."""
    width = COLUMNS * (CELL_PX + GAP_PX) + GAP_PX
    rows_per_split = math.ceil(N_PER_SPLIT / COLUMNS)
    block = LABEL_PX + rows_per_split * (CELL_PX + LABEL_PX + GAP_PX)
    sheet = Image.new("RGB", (width, 2 * block), (30, 30, 30))
    draw = ImageDraw.Draw(sheet)
    for s, split in enumerate(("train", "test")):
        cfg = RandomizationConfig(split=split)
        top = s * block
        _label(draw, (GAP_PX, top + 1), f"split={split}  families={', '.join(cfg.families)}  (2 x 2 tiles)")
        for k in range(N_PER_SPLIT):
            one = dataclasses.replace(cfg, texture_families=(cfg.families[k % len(cfg.families)],))
            app = draw_appearance(one, np.random.default_rng(k), n_robots=2)
            half = Image.fromarray(app.floor_texture[..., :3]).resize((CELL_PX // 2, CELL_PX // 2), Image.BOX)
            tiled = np.tile(np.asarray(half), (2, 2, 1))
            x = GAP_PX + (k % COLUMNS) * (CELL_PX + GAP_PX)
            y = top + LABEL_PX + (k // COLUMNS) * (CELL_PX + LABEL_PX + GAP_PX)
            sheet.paste(Image.fromarray(tiled), (x, y))
            _label(draw, (x, y + CELL_PX), f"{k}: {app.texture_family} {app.floor_texture_repeat_per_m:.1f}/m")
    return sheet


def camera_view(app: EpisodeAppearance) -> np.ndarray:
    """A 64 x 64 pinhole view of the textured floor and the red target, lit by the appearance."""
    n = CAMERA_SIZE_PX
    focal = (n / 2) / math.tan(CAMERA_FOV_X_RAD * app.fov_scale / 2)
    v, u = np.indices((n, n)) + 0.5
    yaw, pitch = app.camera_yaw_pitch_rad
    d = np.stack([np.ones((n, n)), -(u - n / 2) / focal, -(v - n / 2) / focal], axis=-1)
    cp, sp, cy, sy = math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    d = d @ np.array([[cp, 0, -sp], [0, 1, 0], [sp, 0, cp]])  # pitch, + = down
    d = d @ np.array([[cy, sy, 0], [-sy, cy, 0], [0, 0, 1]])  # yaw, + = left
    origin = np.array([0.0, 0.0, CAMERA_HEIGHT_M]) + np.array(app.camera_offset_m)
    sun = max(0.0, -app.light_direction[2])
    shade = np.array(app.ambient_rgb) + sun * np.array(app.light_rgb)
    image = np.zeros((n, n, 3))
    # floor
    down = d[..., 2] < -1e-6
    t_floor = np.where(down, -origin[2] / np.where(down, d[..., 2], -1.0), np.inf)
    hit = origin[:2] + t_floor[..., None] * d[..., :2]
    tex = app.floor_texture[..., :3] / 255.0
    size = tex.shape[0]
    iy = (np.floor(np.nan_to_num(hit[..., 1] * app.floor_texture_repeat_per_m * size)) % size).astype(int)
    ix = (np.floor(np.nan_to_num(hit[..., 0] * app.floor_texture_repeat_per_m * size)) % size).astype(int)
    image[down] = (tex[iy, ix] * shade)[down]
    # target: an upright cylinder; nearest hit in front of the floor
    oc = origin[:2] - np.array([TARGET_DISTANCE_M, 0.0])
    a = (d[..., :2] ** 2).sum(-1)
    b = 2 * (d[..., :2] * oc).sum(-1)
    c = (oc ** 2).sum() - TARGET_RADIUS_M ** 2
    disc = b * b - 4 * a * c
    t_cyl = (-b - np.sqrt(np.maximum(disc, 0.0))) / (2 * a)
    z = origin[2] + t_cyl * d[..., 2]
    on_target = (disc > 0) & (t_cyl > 0) & (z >= 0) & (z <= TARGET_HEIGHT_M) & (t_cyl < t_floor)
    normal = (origin[:2] + t_cyl[..., None] * d[..., :2] + oc - origin[:2]) / TARGET_RADIUS_M
    lambert = np.clip(-(normal * np.array(app.light_direction[:2])).sum(-1), 0.0, 1.0)
    body = np.clip(TARGET_RGB * np.array(app.body_tints[1]), 0.0, 1.0)
    lit = body * (np.array(app.ambient_rgb) + lambert[..., None] * np.array(app.light_rgb))
    image[on_target] = lit[on_target]
    return (np.clip(image, 0.0, 1.0) * 255 + 0.5).astype(np.uint8)


def _showcase(split: str) -> list[tuple[int, EpisodeAppearance]]:
    """The first episodes (seeds from 100) of ``split`` with noise only, blur, JPEG, and both."""
    cfg = RandomizationConfig(split=split)
    wanted = [(False, False), (True, False), (False, True), (True, True)]
    found: dict[tuple[bool, bool], tuple[int, EpisodeAppearance]] = {}
    seed = 100
    while len(found) < len(wanted):
        app = draw_appearance(cfg, np.random.default_rng(seed), n_robots=2)
        found.setdefault((app.blur_length_px > 1, app.jpeg_quality is not None), (seed, app))
        seed += 1
    return [found[key] for key in wanted]


def camera_sheet() -> Image.Image:
    samples = [(split, seed, app) for split in ("train", "test") for seed, app in _showcase(split)]
    view_px = CAMERA_SIZE_PX * CAMERA_SCALE
    pair_px = 2 * view_px + GAP_PX
    cols = 4
    rows = math.ceil(len(samples) / cols)
    sheet = Image.new("RGB", (cols * (pair_px + 3 * GAP_PX) + GAP_PX, rows * (view_px + 2 * LABEL_PX + GAP_PX)),
                      (30, 30, 30))
    draw = ImageDraw.Draw(sheet)
    for i, (split, seed, app) in enumerate(samples):
        clean = camera_view(app)
        dirty = degrade(clean, app, np.random.default_rng(seed))
        x = GAP_PX + (i % cols) * (pair_px + 3 * GAP_PX)
        y = (i // cols) * (view_px + 2 * LABEL_PX + GAP_PX)
        _label(draw, (x, y + 1), f"{split} seed {seed} {app.texture_family}: clean | degraded")
        for j, img in enumerate((clean, dirty)):
            big = Image.fromarray(img).resize((view_px, view_px), Image.NEAREST)
            sheet.paste(big, (x + j * (view_px + GAP_PX), y + LABEL_PX))
        jpeg = "-" if app.jpeg_quality is None else str(app.jpeg_quality)
        _label(draw, (x, y + LABEL_PX + view_px + 1),
               f"sigma {app.noise_sigma:.1f}  blur {app.blur_length_px}px  jpeg {jpeg}")
    return sheet


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OUT_DIR)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for name, sheet in (("floors.png", floors_sheet()), ("camera.png", camera_sheet())):
        path = args.out / name
        sheet.save(path, optimize=True)
        print(f"wrote {path} ({path.stat().st_size // 1024} KiB)")


if __name__ == "__main__":
    main()

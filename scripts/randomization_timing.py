"""Cost of the domain randomisation on this machine: each floor texture family at 128 x 128 (it
runs at every reset), a whole draw_appearance, and each part of degrade on a 64 x 64 image (it
runs at every step). Prints the median and the minimum per call; the minimum is the cost on an
idle core, the median what a busy machine gives.

Run from the repository root: ``python scripts/randomization_timing.py``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable

import numpy as np

from pz_activetrack.randomization.appearance import RandomizationConfig, draw_appearance
from pz_activetrack.randomization.camera import degrade
from pz_activetrack.randomization.textures import TEXTURE_GENERATORS


def _per_call_us(fn: Callable[[], object], calls: int) -> tuple[float, float]:
    fn()  # warm caches
    times = np.empty(calls)
    for i in range(calls):
        start = time.perf_counter()
        fn()
        times[i] = time.perf_counter() - start
    return float(np.median(times) * 1e6), float(times.min() * 1e6)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--texture-calls", type=int, default=200)
    parser.add_argument("--degrade-calls", type=int, default=2000)
    args = parser.parse_args()
    rows: list[tuple[str, float, float]] = []
    for split in ("train", "test"):
        cfg = RandomizationConfig(split=split)
        palette = cfg.floor_palette
        for family in cfg.families:
            rng = np.random.default_rng(0)
            gen = TEXTURE_GENERATORS[family]
            rows.append((f"texture {family} 128px ({split})",
                         *_per_call_us(lambda gen=gen, rng=rng, p=palette: gen(rng, 128, p), args.texture_calls)))
        rng = np.random.default_rng(0)
        rows.append((f"draw_appearance ({split})",
                     *_per_call_us(lambda cfg=cfg, rng=rng: draw_appearance(cfg, rng, 2), args.texture_calls)))
    app = draw_appearance(RandomizationConfig(split="train"), np.random.default_rng(0), 2)
    off = dataclasses.replace(app, noise_sigma=0.0, blur_length_px=0, blur_angle_rad=0.0, jpeg_quality=None)
    image = np.random.default_rng(1).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    cases = {
        "degrade off": off,
        "degrade noise sigma 4": dataclasses.replace(off, noise_sigma=4.0),
        "degrade blur 5 px, 0 rad": dataclasses.replace(off, blur_length_px=5, blur_angle_rad=0.0),
        "degrade blur 5 px, 0.7 rad": dataclasses.replace(off, blur_length_px=5, blur_angle_rad=0.7),
        "degrade JPEG q 50": dataclasses.replace(off, jpeg_quality=50),
        "degrade all three": dataclasses.replace(off, noise_sigma=4.0, blur_length_px=5, blur_angle_rad=0.7,
                                                 jpeg_quality=50),
    }
    for name, case in cases.items():
        rng = np.random.default_rng(2)
        rows.append((f"{name} 64px", *_per_call_us(lambda c=case, r=rng: degrade(image, c, r), args.degrade_calls)))
    width = max(len(name) for name, _, _ in rows)
    print(f"{'':{width}}  median us   min us")
    for name, median, low in rows:
        print(f"{name:{width}}  {median:9.1f}  {low:7.1f}")


if __name__ == "__main__":
    main()

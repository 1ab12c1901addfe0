"""Videos of evaluated episodes (MP4, H.264 via imageio-ffmpeg).

Each frame (800 x 480 pixels, the env's render rate) shows, side by side:

* left: the env's ``rgb_array`` render (480 x 480, top-down, following the robots;
  target red, tracker green), with step, distance error, angle error and the number of
  target pixels written on it, and "TARGET LOST" on the last frame when it was;
* right, top: the tracker's own 64 x 64 camera image, the tracker's whole input,
  enlarged 5 times (nearest neighbour);
* right, bottom: distance and angle error over the whole episode with a cursor at
  the current step.

The episode is played twice from the same seed: first to record its trace (for the
error panel's axes), then rendered. Episodes are deterministic for a seed, and the
second play is checked against the first.
"""

from __future__ import annotations

from pathlib import Path

import imageio.v2 as imageio
import numpy as np
from PIL import Image, ImageDraw

from pz_activetrack.tools.atomic import atomic_output
from pz_activetrack.tools.cli import progress_bar

from .plots import error_panel
from .runner import EpisodeRunner, Trace

OVERVIEW_PX = 480  # the env's render size (EnvConfig.render_size_px)
VIEW_SCALE = 5  # 64 px camera -> 320 px
PANEL_HEIGHT_PX = 160


def record_episode(tracker: str, setup: str, seed: int, mp4_path: str | Path, action_type: str = "discrete",
                   env_overrides: dict | None = None, target: str | None = None, progress: bool = False) -> dict:
    """Write the video of the episode ``seed``; return its metrics and trace."""
    overrides = {**(env_overrides or {}), "render_size_px": OVERVIEW_PX}
    runner = EpisodeRunner(tracker, setup, action_type, overrides, target, render_mode="rgb_array")
    try:
        trace = Trace()
        metrics = runner.run(seed, trace=trace)
        panel, column = error_panel(trace, 64 * VIEW_SCALE, PANEL_HEIGHT_PX)
        fps = runner.env.metadata.get("render_fps", 30)
        bar = progress_bar(total=metrics["steps"] + 1, desc=f"video seed {seed}", unit="frame", enabled=progress,
                           leave=False)
        state = {"step": 0, "errors": []}

        with atomic_output(mp4_path) as tmp:
            writer = imageio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", quality=7,
                                        macro_block_size=16)
            try:
                def on_step(env, observation, info):
                    overview = env.render()
                    view = np.repeat(np.repeat(observation[..., :3], VIEW_SCALE, 0), VIEW_SCALE, 1)
                    side = np.concatenate([view, _panel_with_cursor(panel, column(state["step"]))], axis=0)
                    frame = Image.fromarray(np.concatenate([overview, side], axis=1))
                    draw = ImageDraw.Draw(frame)
                    text = (f"step {state['step']}  distance error {info['distance_error']:.3f} m  "
                            f"angle error {info['angle_error']:.3f} rad  target px {info['target_pixels']}")
                    draw.rectangle((0, OVERVIEW_PX - 16, OVERVIEW_PX, OVERVIEW_PX), fill=(0, 0, 0))
                    draw.text((4, OVERVIEW_PX - 14), text, fill=(255, 255, 255))
                    if state["step"] and state["step"] == trace.lost_step:
                        draw.text((OVERVIEW_PX // 2 - 40, OVERVIEW_PX // 2 + 40), "TARGET LOST", fill=(255, 255, 0))
                    writer.append_data(np.asarray(frame))
                    state["errors"].append(info["distance_error"])
                    state["step"] += 1
                    bar.update()

                replay = runner.run(seed, on_step=on_step)
            finally:
                writer.close()
                bar.close()
            if replay != metrics or not np.allclose(state["errors"][1:], trace.distance_error_m):
                raise RuntimeError(f"seed {seed} did not replay identically with rendering on; video not written")
    finally:
        runner.close()
    return {**metrics, "video": str(mp4_path), "trace": trace}


def _panel_with_cursor(panel: np.ndarray, x: int) -> np.ndarray:
    image = panel.copy()
    x = int(np.clip(x, 0, image.shape[1] - 1))
    image[:, max(0, x - 1): x + 1] = (200, 0, 200)
    return image

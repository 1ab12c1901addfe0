"""A short demo: one episode of a scripted target and the privileged tracker.

    python -m pz_activetrack.tools.demo --out demo_output

writes ``episode.mp4`` (top-down view following the robots, the tracker's 64 x 64 camera
inset top-left) and ``summary.json`` (steps, lost or not, mean distance and angle
error, return), and prints the summary. The target is ``ConstantWheels`` (the paper's
setup 1); the tracker is :class:`pz_activetrack.policies.controllers.PrivilegedTracker`, which
reads the true relative pose: a reference for what a camera-only learner should reach.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import imageio.v2 as imageio
import numpy as np

from scripted_targets import ConstantWheels

from ..config import ActionType
from ..envs.env import ActiveTrackingEnv
from ..policies.controllers import PrivilegedTracker
from ..sim.scene import TARGET, TRACKER
from .atomic import write_json_atomic
from .cli import OutputOptions, check_writable, info, parse, progress_bar, run_main

PROG = "python -m pz_activetrack.tools.demo"


def run_demo(out: Path, seed: int = 0, max_cycles: int = 1000, action_type: str = "continuous",
             video: bool = True, progress: bool = True) -> dict:
    """Run one episode; write the video and the summary under ``out``; return the summary."""
    env = ActiveTrackingEnv(
        action_type=action_type, max_cycles=max_cycles, render_mode="rgb_array" if video else None
    )
    tracker, target = PrivilegedTracker(env.config), ConstantWheels()
    observations, infos = env.reset(seed=seed)
    tracker.reset(seed)
    target.reset(seed)
    out.mkdir(parents=True, exist_ok=True)
    video_path = out / "episode.mp4"
    tmp_video = out / ".episode.tmp.mp4"
    writer = (
        imageio.get_writer(tmp_video, fps=env.metadata["render_fps"], codec="libx264",
                           quality=7, macro_block_size=16)
        if video else None
    )
    distance_errors, angle_errors, total_return, steps, lost = [], [], 0.0, 0, False
    start = time.perf_counter()
    finished = False
    try:
        if writer:
            writer.append_data(env.render())
        with progress_bar(total=max_cycles, desc="demo episode", unit="step", enabled=progress) as bar:
            while env.agents:
                actions = {
                    TRACKER: tracker.act(infos[TRACKER]),
                    TARGET: target.act(observations[TARGET]),
                }
                observations, rewards, terminations, _, infos = env.step(actions)
                step_info = infos[TRACKER]
                distance_errors.append(step_info["distance_error"])
                angle_errors.append(step_info["angle_error"])
                total_return += rewards[TRACKER]
                steps += 1
                lost = bool(terminations[TRACKER])
                if writer:
                    writer.append_data(env.render())
                bar.update()
        finished = True
    finally:
        if writer:
            writer.close()
        if not finished:
            tmp_video.unlink(missing_ok=True)  # no half-written video left behind
        env.close()
    if video:
        os.replace(tmp_video, video_path)
    summary = {
        "seed": seed,
        "target_policy": repr(target),
        "target_wheels": [float(w) for w in target.wheels],
        "tracker": "PrivilegedTracker",
        "action_type": action_type,
        "reward": env.config.reward,
        "steps": steps,
        "max_cycles": max_cycles,
        "target_lost": lost,
        "mean_distance_error_m": float(np.mean(distance_errors)),
        "mean_angle_error_rad": float(np.mean(angle_errors)),
        "tracker_return": float(total_return),
        "wall_clock_s": round(time.perf_counter() - start, 2),
        "video": str(video_path) if video else None,
    }
    write_json_atomic(out / "summary.json", summary)
    return summary


@dataclass(frozen=True)
class DemoCommand(OutputOptions):
    """Run one demo episode (scripted target, privileged tracker); write a video and a summary."""

    out: Path = Path("demo_output")
    """output folder"""
    seed: int = 0
    """episode seed"""
    max_cycles: int = 1000
    """episode length in steps"""
    action_type: ActionType = "continuous"
    """the tracker's action space"""
    video: bool = True
    """write the video"""


def main(argv: list[str] | None = None) -> int:
    def body(args: list[str]) -> int:
        c = parse(DemoCommand, args, PROG)
        check_writable(c.out)
        summary = run_demo(c.out, c.seed, c.max_cycles, c.action_type, video=c.video)
        info(json.dumps(summary, indent=2))
        return 0

    return run_main(PROG, body, argv)


if __name__ == "__main__":
    sys.exit(main())

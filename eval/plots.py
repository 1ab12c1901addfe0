"""Plots of one evaluated episode from a :class:`eval.runner.Trace` (PNG, drawn on matplotlib's Agg canvas).

* :func:`plot_trajectory`: top-down paths of the target (red) and the tracker (green),
  start points as circles, the point where the target was lost as a black cross;
* :func:`plot_errors`: distance error |d - s| (m) and angle error (rad) over the
  control steps, the lost step as a vertical line;
* :func:`error_panel`: the same curves as an RGB array of a given size, for the
  video's side panel, with the function that maps a step to its pixel column.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from pz_activetrack.tools.atomic import atomic_output

TARGET_COLOUR, TRACKER_COLOUR = "tab:red", "tab:green"


def plot_trajectory(trace, png_path: str | Path, title: str = "") -> None:
    target, tracker = np.asarray(trace.target_xy), np.asarray(trace.tracker_xy)
    fig = Figure(figsize=(5, 5), dpi=100)
    ax = fig.add_subplot(111)
    ax.plot(target[:, 0], target[:, 1], color=TARGET_COLOUR, lw=1.2, label="target")
    ax.plot(tracker[:, 0], tracker[:, 1], color=TRACKER_COLOUR, lw=1.2, label="tracker")
    ax.plot(*target[0], "o", color=TARGET_COLOUR, ms=6)
    ax.plot(*tracker[0], "o", color=TRACKER_COLOUR, ms=6)
    if trace.lost_step is not None:
        ax.plot(*tracker[-1], "x", color="black", ms=10, mew=2, label=f"lost at step {trace.lost_step}")
        ax.plot(*target[-1], "x", color="black", ms=10, mew=2)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or "top-down trajectories (circles: start)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    _save(fig, png_path)


def _draw_errors(fig, trace, small: bool = False):
    steps = np.arange(1, len(trace.distance_error_m) + 1)
    ax = fig.add_subplot(111)
    ax.plot(steps, trace.distance_error_m, color="tab:blue", lw=0.8 if small else 1.0)
    ax.set_xlabel("control step", fontsize=6 if small else 9)
    ax.set_ylabel("distance error (m)", color="tab:blue", fontsize=6 if small else 9)
    ax.set_xlim(0, max(len(steps), 1))
    ax.set_ylim(bottom=0)
    twin = ax.twinx()
    twin.plot(steps, trace.angle_error_rad, color="tab:orange", lw=0.8 if small else 1.0)
    twin.set_ylabel("angle error (rad)", color="tab:orange", fontsize=6 if small else 9)
    twin.set_ylim(bottom=0)
    if trace.lost_step is not None:
        ax.axvline(trace.lost_step, color="black", ls="--", lw=1)
    if small:
        for a in (ax, twin):
            a.tick_params(labelsize=5, length=2, pad=1)
    return ax


def plot_errors(trace, png_path: str | Path, title: str = "") -> None:
    fig = Figure(figsize=(7, 3), dpi=100)
    ax = _draw_errors(fig, trace)
    ax.set_title(title or "tracking errors over the episode", fontsize=9)
    fig.tight_layout()
    _save(fig, png_path)


def error_panel(trace, width_px: int, height_px: int):
    """(RGB uint8 image, step -> pixel column) of the error curves at exactly this size."""
    fig = Figure(figsize=(width_px / 100, height_px / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = _draw_errors(fig, trace, small=True)
    fig.tight_layout(pad=0.3)
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba())[..., :3].copy()
    transform = ax.transData

    def column(step: int) -> int:
        return int(round(transform.transform((step, 0))[0]))

    return image, column


def _save(fig, png_path: str | Path) -> None:
    with atomic_output(png_path) as tmp:
        fig.savefig(tmp, format="png")

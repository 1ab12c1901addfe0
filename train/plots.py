"""Learning curves from a run's ``episodes.csv``, and of a ``python -m train.rllib`` run from its
``progress.csv`` (PNG, drawn on matplotlib's Agg canvas)."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from pz_activetrack.tools.atomic import atomic_output


def _smooth(values: np.ndarray, window: int) -> np.ndarray:
    if len(values) < window:
        return values
    kernel = np.ones(window) / window
    return np.convolve(values, kernel, mode="valid")


def plot_learning_curve(csv_path: str | Path, png_path: str | Path, title: str = "") -> None:
    with open(csv_path) as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        return
    episode = np.array([int(r["episode"]) for r in rows])
    length = np.array([int(r["length"]) for r in rows])
    error = np.array([float(r["mean_distance_error_m"]) for r in rows])
    window = max(1, min(10, len(rows) // 5))
    fig = Figure(figsize=(10, 3.6))
    ax1, ax2 = fig.subplots(1, 2)
    ax1.plot(episode, length, ".", alpha=0.35, label="episode")
    ax1.plot(episode[window - 1:], _smooth(length, window), label=f"mean of {window}")
    ax1.set(xlabel="training episode", ylabel="steps per episode (max 1000)", ylim=(0, 1050))
    ax1.legend(loc="lower right")
    ax2.plot(episode, error, ".", alpha=0.35)
    ax2.plot(episode[window - 1:], _smooth(error, window))
    ax2.set(xlabel="training episode", ylabel="mean distance error (m)")
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_output(png_path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")


def _column(rows: list[dict], name: str) -> np.ndarray:
    return np.array([float(r[name]) if r.get(name) not in (None, "") else np.nan for r in rows])


def plot_selfplay_curves(csv_path: str | Path, png_path: str | Path, title: str = "") -> None:
    """Learning curves of both agents from a ``python -m train.rllib`` run's ``progress.csv``
    (RLlib's means over the last 100 episodes, per iteration, against env steps)."""
    with open(csv_path) as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        return
    steps = _column(rows, "env_steps")
    fig = Figure(figsize=(11, 7))
    (ax1, ax2), (ax3, ax4) = fig.subplots(2, 2, sharex=True)
    ax1.plot(steps, _column(rows, "tracker_return_mean"), label="tracker")
    ax1.plot(steps, _column(rows, "target_return_mean"), label="target")
    ax1.axhline(0.0, color="grey", lw=0.6)
    ax1.set(ylabel="episode return (zero-sum)")
    ax1.legend(loc="best")
    ax2.plot(steps, _column(rows, "episode_len_mean"), color="C2")
    ax2.set(ylabel="steps per episode")
    lost = ax2.twinx()
    lost.plot(steps, _column(rows, "lost_rate"), color="C3", ls="--")
    lost.set(ylabel="lost rate (dashed)", ylim=(-0.05, 1.05))
    ax3.plot(steps, _column(rows, "distance_error_m"), color="C4")
    ax3.set(xlabel="env steps", ylabel="mean distance error (m)")
    ax4.plot(steps, _column(rows, "tracker_entropy"), label="tracker")
    ax4.plot(steps, _column(rows, "target_entropy"), label="target")
    ax4.set(xlabel="env steps", ylabel="policy entropy")
    ax4.legend(loc="best")
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_output(png_path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")


if __name__ == "__main__":
    # python -m train.plots RUN/progress.csv OUT.png [TITLE]: the curves of a train.rllib run
    plot_selfplay_curves(sys.argv[1], sys.argv[2], " ".join(sys.argv[3:]))

"""Learning curves from a run's ``episodes.csv`` (PNG, via matplotlib's Agg backend)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np


def _smooth(values: np.ndarray, window: int) -> np.ndarray:
    if len(values) < window:
        return values
    kernel = np.ones(window) / window
    return np.convolve(values, kernel, mode="valid")


def plot_learning_curve(csv_path: str | Path, png_path: str | Path, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(csv_path) as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        return
    episode = np.array([int(r["episode"]) for r in rows])
    length = np.array([int(r["length"]) for r in rows])
    error = np.array([float(r["mean_distance_error_m"]) for r in rows])
    window = max(1, min(10, len(rows) // 5))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.6))
    ax1.plot(episode, length, ".", alpha=0.35, label="episode")
    ax1.plot(episode[window - 1:], _smooth(length, window), label=f"mean of {window}")
    ax1.set(xlabel="training episode", ylabel="steps per episode (max 1000)", ylim=(0, 1050))
    ax1.legend(loc="lower right")
    ax2.plot(episode, error, ".", alpha=0.35)
    ax2.plot(episode[window - 1:], _smooth(error, window))
    ax2.set(xlabel="training episode", ylabel="mean distance error (m)")
    fig.suptitle(title)
    fig.tight_layout()
    tmp = Path(png_path).with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    tmp.replace(png_path)

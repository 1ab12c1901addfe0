"""A tracker of your own for the benchmark: ``python -m eval benchmark --tracker
examples.benchmark_tracker:RedBlobTracker --out results/benchmark/red_blob`` (docs/benchmark.md).

It steers towards the red pixels of its 64 x 64 camera image (the paper's target is red) and
drives on while the blob is smaller than at the safe distance: a few lines of NumPy, no
learning. Any class constructed without arguments with ``reset(seed)``, ``act(observation)``
and an ``action_type`` attribute can be scored the same way.
"""

from __future__ import annotations

import numpy as np


class RedBlobTracker:
    action_type = "continuous"  # wheel speeds (left, right) in [-1, 1]; "discrete" gets an action index

    TARGET_SHARE = 0.17  # share of the image the red target fills at about 0.2 m

    def reset(self, seed: int | None = None) -> None:
        self.turn = 1.0  # which way to search when the target is out of view

    def act(self, observation: np.ndarray) -> np.ndarray:
        image = observation.astype(np.float32)
        red = (image[..., 0] > 120) & (image[..., 0] > 2 * image[..., 1]) & (image[..., 0] > 2 * image[..., 2])
        if not red.any():
            return np.array([-0.3 * self.turn, 0.3 * self.turn], np.float32)  # turn on the spot
        columns = np.nonzero(red)[1]
        offset = (columns.mean() - (red.shape[1] - 1) / 2) / (red.shape[1] / 2)  # -1 left .. 1 right
        self.turn = -1.0 if offset > 0 else 1.0
        forward = float(np.clip(4.0 * (self.TARGET_SHARE - red.mean()), -0.5, 0.8))
        steer = float(np.clip(0.8 * offset, -0.5, 0.5))
        return np.clip(np.array([forward + steer, forward - steer], np.float32), -1.0, 1.0)

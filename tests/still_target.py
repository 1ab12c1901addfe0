"""A bring-your-own target for the tests: it stands still (loaded as ``tests.still_target:StillTarget``)."""

import numpy as np


class StillTarget:
    def reset(self, seed=None) -> None:
        pass

    def act(self, observation) -> np.ndarray:
        return np.zeros(2, np.float32)

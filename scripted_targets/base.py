"""The policy protocol shared by scripted and learned policies."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    """Anything that drives one agent of the environment.

    ``reset(seed)`` is called at the start of every episode (``seed`` may be None: keep
    drawing from the current stream); ``act(observation)`` receives the agent's own
    observation (an image for the tracker, the 15-vector for the target) and returns an
    action from that agent's action space.
    """

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, observation: Any) -> np.ndarray | int: ...

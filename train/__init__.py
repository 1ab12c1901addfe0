"""Training trackers with Stable-Baselines3 PPO through SuperSuit: ``python -m train --help``."""

from .config import TrainConfig

__all__ = ["TrainConfig"]

"""pz-activetrack: active visual tracking with two e-puck robots in SAPIEN, for PettingZoo.

Entry points, following PettingZoo's own environments:

>>> import pz_activetrack
>>> par = pz_activetrack.parallel_env(action_type="continuous")   # ParallelEnv
>>> aec = pz_activetrack.env()                                    # AEC (converted)
>>> pz_activetrack.raw_env                                        # the ParallelEnv class
>>> import pettingzoo
>>> par = pettingzoo.make("parallel", "pz_activetrack/ActiveTracking-v0")
>>> aec = pettingzoo.make("aec", "pz_activetrack/ActiveTracking-v0")
>>> envs = pz_activetrack.make_vector_env("setup1", num_envs=8)    # Gymnasium VectorEnv, worker processes
>>> env = pz_activetrack.setups.make_env("setup2")                # a setup by name, tracker only

Importing this package opens no GPU/Vulkan device; the SAPIEN scene is built at the
first ``reset()``, which raises :class:`NoRenderingDeviceError` (naming the setup
command) when no Vulkan device exists.
"""

from __future__ import annotations

import sys
from typing import Any

import gymnasium
import pettingzoo
from pettingzoo.utils.conversions import parallel_to_aec

from .config import CameraConfig, EnvConfig, EpuckSpec, ObstacleSpec, WorldConfig
from .envs import setups
from .envs.env import ActiveTrackingEnv
from .exceptions import (
    ActiveTrackError,
    CheckpointError,
    EpisodeStateError,
    InvalidActionError,
    NoRenderingDeviceError,
)
from .sim.scene import TARGET, TRACKER
from .vector.vector_env import TrackingVectorEnv, VectorEnvOptions, make_vector_env

__version__ = "0.1.0"
ENV_ID = "pz_activetrack/ActiveTracking-v0"
TRACKER_ENV_ID = "pz_activetrack/Tracker-v0"  # Gymnasium, single agent (the tracker)

raw_env = ActiveTrackingEnv
# The setups by name are public as pz_activetrack.setups (the module is pz_activetrack.envs.setups):
# registered under that name too, so that `import pz_activetrack.setups` and
# `from pz_activetrack.setups import make_env` find it.
sys.modules[f"{__name__}.setups"] = setups


def parallel_env(**kwargs: Any) -> ActiveTrackingEnv:
    """The environment as a PettingZoo ``ParallelEnv``; kwargs are ``EnvConfig`` fields."""
    return ActiveTrackingEnv(**kwargs)


def env(**kwargs: Any):
    """The environment as a PettingZoo ``AECEnv`` (``parallel_to_aec`` of :func:`parallel_env`)."""
    return parallel_to_aec(ActiveTrackingEnv(**kwargs))


def _register() -> None:
    # PettingZoo's registry (pettingzoo.make) exists from 1.27 on; older PettingZoo
    # (e.g. 1.26, which AgileRL 2.8+ requires) has none: the env works without it.
    if hasattr(pettingzoo, "register"):
        for kind, entry in (("parallel", parallel_env), ("aec", env)):
            registry = pettingzoo.parallel_registry if kind == "parallel" else pettingzoo.aec_registry
            if ENV_ID not in registry:
                pettingzoo.register(kind, ENV_ID, entry_point=entry)
    if TRACKER_ENV_ID not in gymnasium.registry:
        # no max_episode_steps: the env truncates at max_cycles itself
        gymnasium.register(TRACKER_ENV_ID, entry_point="pz_activetrack.envs.gym_tracker:TrackerEnv")


_register()

__all__ = [
    "TRACKER_ENV_ID", "ActiveTrackError", "CheckpointError", "ActiveTrackingEnv", "CameraConfig", "ENV_ID", "EnvConfig",
    "EpisodeStateError", "EpuckSpec", "InvalidActionError", "NoRenderingDeviceError",
    "ObstacleSpec", "TARGET", "TRACKER", "TrackingVectorEnv", "VectorEnvOptions", "WorldConfig", "env",
    "make_vector_env", "parallel_env", "raw_env", "setups",
]

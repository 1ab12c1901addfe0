"""A single-agent Gymnasium view of the tracker: ``pz_activetrack/Tracker-v0``.

>>> import gymnasium, pz_activetrack
>>> env = gymnasium.make("pz_activetrack/Tracker-v0", setup="setup1", action_type="continuous")

The target is driven by the setup's scripted policy (or ``target_policy=...``); the
observation, action, reward, termination and truncation are the tracker's from the
PettingZoo env (see :mod:`pz_activetrack.envs.env`), the info dict is the tracker's info.
Keyword arguments other than ``setup``, ``target_policy`` and ``render_mode`` are
:class:`pz_activetrack.config.EnvConfig` fields. Passes Stable-Baselines3's ``check_env``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from ..sim.scene import TRACKER
from .setups import make_env


class TrackerEnv(gym.Env):
    """The tracker alone, the target scripted (see module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 31.25}

    def __init__(self, setup: str = "setup1", target_policy: Any = None, render_mode: str | None = None,
                 **env_kwargs: Any) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.setup = setup
        self.render_mode = render_mode
        self.multi_agent_env = make_env(setup, target_policy, render_mode=render_mode, **env_kwargs)
        self.observation_space = self.multi_agent_env.observation_space(TRACKER)
        self.action_space = self.multi_agent_env.action_space(TRACKER)

    @property
    def config(self):
        return self.multi_agent_env.unwrapped.config

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        observations, infos = self.multi_agent_env.reset(seed=seed, options=options)
        return observations[TRACKER], infos[TRACKER]

    def step(self, action):
        observations, rewards, terminations, truncations, infos = self.multi_agent_env.step({TRACKER: action})
        return (observations[TRACKER], rewards[TRACKER], terminations[TRACKER], truncations[TRACKER],
                infos[TRACKER])

    def render(self):
        return self.multi_agent_env.render()

    def close(self) -> None:
        self.multi_agent_env.close()

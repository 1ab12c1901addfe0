"""The arenas of one vector-env worker, stepped as one batch: :class:`ArenaBatch`.

This is the building block of :func:`pz_activetrack.vector.vector_env.make_vector_env`
(each worker process holds one), not a vector env of its own: use ``make_vector_env``,
the library's one vector env, to step many envs.

>>> from pz_activetrack.vector.arenas import ArenaBatch
>>> batch = ArenaBatch("setup1", num_envs=8, seed=0)
>>> images, infos = batch.reset()                 # (8, 64, 64, 3) uint8
>>> images, rewards, terminated, truncated, infos = batch.step(actions)   # actions: (8,) or (8, 2)

Each arena is its own SAPIEN scene (an :class:`ActiveTrackingEnv`) with its own target
policy; all scenes share the process's one renderer (:mod:`pz_activetrack.rendering.renderer`). A batch step
runs in two passes: first every arena advances its physics and asks for its camera
frame (:meth:`ActiveTrackingEnv.begin_step`), then every arena computes rewards and
sensing and reads its frame (:meth:`ActiveTrackingEnv.finish_step`), so that the
renderer draws the frames of later arenas while Python finishes the earlier ones.

Finished arenas reset themselves within the step, as Gymnasium's same-step autoreset
does (``AutoresetMode.SAME_STEP``), with one info dict per arena: for an arena that
ended, the image returned is the first of its next episode, ``infos[i]`` is that
episode's reset info plus ``"final_obs"`` (the last image) and ``"final_info"`` (the last
step's info), the per-env form of ``SyncVectorEnv``'s same-step infos.

Arena ``i`` is seeded with ``seed + i`` at the first reset and its target policy as
:class:`pz_activetrack.envs.wrappers.PolicyAgentWrapper` seeds it, so arena ``i`` plays
exactly the episodes of ``setups.make_env(setup).reset(seed=seed + i)`` (tested).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..envs import setups
from ..envs.wrappers import derived_seed
from ..exceptions import ConfigError
from ..sim.scene import TARGET, TRACKER


class ArenaBatch:
    """``num_envs`` tracker-only arenas of one setup (see module docstring)."""

    def __init__(self, setup: str = "setup1", num_envs: int = 8, seed: int | None = 0, target_policies=None,
                 **env_kwargs: Any) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        self.num_envs = num_envs
        self.envs = [setups.make_parallel_env(setup, **env_kwargs) for _ in range(num_envs)]
        require_one_pair(self.envs[0])
        if target_policies is None:
            target_policies = [setups.target_policy(setup) for _ in range(num_envs)]
        if len(target_policies) != num_envs:
            raise ValueError(f"need {num_envs} target policies, got {len(target_policies)}")
        self.target_policies = list(target_policies)
        self.single_observation_space = self.envs[0].observation_space(TRACKER)
        self.single_action_space = self.envs[0].action_space(TRACKER)
        self._seed = seed
        self._target_obs: list = [None] * num_envs
        self._started = False

    def _reset_one(self, i: int, seed: int | None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        observations, infos = self.envs[i].reset(seed=seed, options=options)
        self.target_policies[i].reset(derived_seed(seed, TARGET))
        self._target_obs[i] = observations[TARGET]
        return observations[TRACKER], infos[TRACKER]

    def reset(self, seed: int | Sequence[int | None] | None = None, options: dict | None = None,
              out: np.ndarray | None = None) -> tuple[np.ndarray, list[dict]]:
        """Reset every arena: arena ``i`` with ``seed + i``, or with ``seed[i]`` for a sequence
        of seeds (``None`` defaults to the constructor's seed at the first reset).
        ``out``: write the images into this ``(num_envs, H, W, 3)`` array (returned)."""
        seed = self._seed if seed is None and not self._started else seed
        self._started = True
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"need one seed per arena ({self.num_envs}), got {len(seeds)}")
        pairs = [self._reset_one(i, seeds[i], options) for i in range(self.num_envs)]
        return _stacked([p[0] for p in pairs], out), [p[1] for p in pairs]

    def step(self, actions, out: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        """One step of every arena; finished arenas reset (module docstring). ``out``: write
        the images into this ``(num_envs, H, W, 3)`` array (returned)."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if len(actions) != self.num_envs:
            raise ValueError(f"need one action per arena ({self.num_envs}), got {len(actions)}")
        for i, env in enumerate(self.envs):
            env.begin_step({TRACKER: actions[i], TARGET: self.target_policies[i].act(self._target_obs[i])})
        images, rewards = [], np.zeros(self.num_envs, np.float64)  # the env's Python floats, exactly
        terminated, truncated = np.zeros(self.num_envs, bool), np.zeros(self.num_envs, bool)
        infos = []
        for i, env in enumerate(self.envs):
            obs, rew, term, trunc, info = env.finish_step()
            self._target_obs[i] = obs[TARGET]
            image, info = obs[TRACKER], dict(info[TRACKER])
            rewards[i], terminated[i], truncated[i] = rew[TRACKER], term[TRACKER], trunc[TRACKER]
            if terminated[i] or truncated[i]:
                final_obs, final_info = image, info
                image, info = self._reset_one(i, None)
                info = {**info, "final_obs": final_obs, "final_info": final_info}
            images.append(image)
            infos.append(info)
        return _stacked(images, out), rewards, terminated, truncated, infos

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _stacked(images: list[np.ndarray], out: np.ndarray | None) -> np.ndarray:
    if out is None:
        return np.stack(images)
    for i, image in enumerate(images):
        out[i] = image
    return out


def require_one_pair(env) -> None:
    """Vector envs give the tracker's view of one tracker and one target per arena; teams
    are PettingZoo envs (``setups.make_parallel_env``) or SuperSuit's vector env."""
    if len(env.possible_agents) != 2:
        raise ConfigError(f"vector envs run one tracker and one target per arena; this config has agents "
                          f"{env.possible_agents}: use setups.make_parallel_env, or train teams with "
                          "vec_backend='supersuit'")

"""PPO with the paper's learner-side details, as a Stable-Baselines3 ``PPO`` subclass.

:class:`TrackerPPO` changes two things in SB3's PPO:

* **Rollout collection** (:meth:`TrackerPPO.collect_rollouts`, our own loop):

  - *per-episode min-max normalisation* of the rewards (the paper, for the negative and
    TD rewards): after a rollout, each episode's rewards ``r`` become
    ``(r - min) / (max - min)`` over that episode, 0 where the episode's rewards are all
    equal. The whole episode is needed, so this happens in the learner, on the stored
    rollout, before returns and advantages are computed. An episode cut by the rollout
    boundary is normalised over the part inside this rollout (each part of it is
    normalised on its own); with ``n_steps`` = the episode length (1000) every rollout
    holds at least one whole episode.
  - *time-limit bootstrap*: when an episode ends by truncation at ``max_cycles`` (the
    env reports it as ``info["TimeLimit.truncated"]``, see :mod:`train.envs`), the
    value of its terminal observation, ``gamma * V(s_T)``, is added to the last reward
    *after* normalisation, so the time limit is not mistaken for the end of the task.

* **Learning rates** (:meth:`TrackerPPO._update_learning_rate`): SB3 sets every
  parameter group to one rate; here the actor and critic groups built by
  :class:`train.network.TrackerPolicy` keep their own (Table I: 1e-4 / 3e-4). Both
  survive ``save``/``load`` (they are policy constructor arguments).
"""

from __future__ import annotations

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.utils import obs_as_tensor


def minmax_normalize_episodes(rewards: np.ndarray, episode_starts: np.ndarray) -> np.ndarray:
    """Min-max normalise ``rewards`` (n_steps x n_envs) per episode, in place.

    ``episode_starts[t, i]`` is 1 where a new episode begins at step t in env i (SB3's
    rollout-buffer convention). Returns ``rewards``.
    """
    n_steps, n_envs = rewards.shape
    for env in range(n_envs):
        starts = [0] + [t for t in range(1, n_steps) if episode_starts[t, env]] + [n_steps]
        for begin, end in zip(starts[:-1], starts[1:], strict=True):
            segment = rewards[begin:end, env]
            low, high = segment.min(), segment.max()
            rewards[begin:end, env] = (segment - low) / (high - low) if high > low else 0.0
    return rewards


class TrackerPPO(PPO):
    """SB3 PPO with per-episode min-max rewards, time-limit bootstrap and per-group
    learning rates (see module docstring). ``minmax_rewards`` switches the first."""

    def __init__(self, *args, minmax_rewards: bool = True, **kwargs) -> None:
        self.minmax_rewards = minmax_rewards
        super().__init__(*args, **kwargs)

    def _update_learning_rate(self, optimizers) -> None:
        """Keep the actor and critic groups at their own rates (constant, as Table I)."""
        optimizers = optimizers if isinstance(optimizers, list) else [optimizers]
        rates = {"actor": self.policy.actor_lr, "critic": self.policy.critic_lr}
        for optimizer in optimizers:
            for group in optimizer.param_groups:
                group["lr"] = rates.get(group.get("name"), group["lr"])
        if getattr(self, "_logger", None) is not None:
            self.logger.record("train/learning_rate_actor", rates["actor"])
            self.logger.record("train/learning_rate_critic", rates["critic"])

    def collect_rollouts(self, env, callback, rollout_buffer, n_rollout_steps: int) -> bool:
        assert self._last_obs is not None, "no previous observation: call learn(), which resets the env"
        self.policy.set_training_mode(False)
        rollout_buffer.reset()
        bootstrap = np.zeros((n_rollout_steps, env.num_envs), np.float32)
        callback.on_rollout_start()
        for step in range(n_rollout_steps):
            with th.no_grad():
                actions, values, log_probs = self.policy(obs_as_tensor(self._last_obs, self.device))
            actions = actions.cpu().numpy()
            env_actions = actions
            if isinstance(self.action_space, spaces.Box):
                env_actions = np.clip(actions, self.action_space.low, self.action_space.high)
            new_obs, rewards, dones, infos = env.step(env_actions)
            self.num_timesteps += env.num_envs
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            for i, done in enumerate(dones):
                terminal = infos[i].get("terminal_observation")
                if done and terminal is not None and infos[i].get("TimeLimit.truncated", False):
                    with th.no_grad():
                        terminal_value = self.policy.predict_values(self.policy.obs_to_tensor(terminal)[0])
                    bootstrap[step, i] = float(terminal_value.item())
            if isinstance(self.action_space, spaces.Discrete):
                actions = actions.reshape(-1, 1)
            rollout_buffer.add(self._last_obs, actions, rewards, self._last_episode_starts, values, log_probs)
            self._last_obs = new_obs
            self._last_episode_starts = dones
        if self.minmax_rewards:
            minmax_normalize_episodes(rollout_buffer.rewards, rollout_buffer.episode_starts)
        rollout_buffer.rewards += self.gamma * bootstrap
        with th.no_grad():
            last_values = self.policy.predict_values(obs_as_tensor(new_obs, self.device))
        rollout_buffer.compute_returns_and_advantage(last_values=last_values, dones=dones)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

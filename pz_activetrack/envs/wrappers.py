"""Drive one agent of a PettingZoo ParallelEnv with a policy, hiding it from the learner.

>>> from pz_activetrack.envs.wrappers import PolicyAgentWrapper
>>> from scripted_targets import ConstantWheels
>>> env = PolicyAgentWrapper(pz_activetrack.parallel_env(), "target_0", ConstantWheels())
>>> env.possible_agents          # train the tracker against the script
['tracker_0']

The wrapped agent disappears from ``agents``, ``possible_agents`` and the spaces; each
step its action comes from ``policy.act(its own last observation)``, and at each
``reset(seed)`` the policy is reset with a seed derived from ``seed`` and the agent's
name (``None`` stays ``None``), so a seeded episode is reproducible end to end. Works
for either agent, and wrappers nest (a learned tracker and a learned target around the
same env leave no agent, which is useful for evaluation). The result is still a valid
``ParallelEnv`` (``parallel_api_test`` passes).
"""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

from ..exceptions import InvalidActionError


def derived_seed(seed: int | None, agent: str) -> int | None:
    """A per-agent seed from an episode seed: stable across processes and Python runs."""
    if seed is None:
        return None
    return int(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, zlib.crc32(agent.encode())]).generate_state(1)[0])


class PolicyAgentWrapper(ParallelEnv):
    """``env`` with ``agent`` removed and driven by ``policy`` (see module docstring)."""

    def __init__(self, env: ParallelEnv, agent: str, policy: Any) -> None:
        if agent not in env.possible_agents:
            raise KeyError(f"cannot wrap unknown agent {agent!r}; the env has {env.possible_agents}")
        if not (callable(getattr(policy, "act", None)) and callable(getattr(policy, "reset", None))):
            raise TypeError(
                f"policy for {agent} must have reset(seed) and act(observation) "
                f"(scripted_targets.Policy), got {type(policy).__name__}"
            )
        self.env = env
        self.agent = agent
        self.policy = policy
        self.metadata = env.metadata
        self.possible_agents = [a for a in env.possible_agents if a != agent]
        self._observation = None
        self.last_policy_reward = 0.0  # the hidden agent's reward of the last step
        self.last_policy_info: dict = {}

    # -- PettingZoo API ----------------------------------------------------------
    @property
    def agents(self) -> list[str]:
        return [a for a in self.env.agents if a != self.agent]

    @property
    def render_mode(self):
        return self.env.render_mode

    @property
    def unwrapped(self) -> ParallelEnv:
        return self.env.unwrapped

    def observation_space(self, agent: str):
        return self.env.observation_space(self._visible(agent))

    def action_space(self, agent: str):
        return self.env.action_space(self._visible(agent))

    def _visible(self, agent: str) -> str:
        if agent == self.agent:
            raise KeyError(f"agent {agent!r} is driven by the wrapped policy; visible agents: {self.possible_agents}")
        return agent

    def reset(self, seed: int | None = None, options: dict | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        self.policy.reset(derived_seed(seed, self.agent))
        self._observation = observations.get(self.agent)
        self.last_policy_reward, self.last_policy_info = 0.0, infos.get(self.agent, {})
        return _without(observations, self.agent), _without(infos, self.agent)

    def step(self, actions: dict):
        if isinstance(actions, dict) and self.agent in actions:
            raise InvalidActionError(
                f"got an action for {self.agent!r}, which is driven by the wrapped policy "
                f"{type(self.policy).__name__}; act only for {self.agents}"
            )
        full = dict(actions) if isinstance(actions, dict) else actions
        if isinstance(full, dict) and self.agent in self.env.agents:
            full[self.agent] = self.policy.act(self._observation)
        observations, rewards, terminations, truncations, infos = self.env.step(full)
        self._observation = observations.get(self.agent, self._observation)
        self.last_policy_reward = rewards.get(self.agent, 0.0)
        self.last_policy_info = infos.get(self.agent, {})
        return tuple(_without(d, self.agent) for d in (observations, rewards, terminations, truncations, infos))

    def render(self):
        return self.env.render()

    def close(self) -> None:
        self.env.close()

    def state(self):
        return self.env.state()

    @property
    def state_space(self):
        return self.env.state_space

    def __str__(self) -> str:
        return f"PolicyAgentWrapper<{self.env}, {self.agent}={self.policy!r}>"


def _without(d: dict, agent: str) -> dict:
    return {k: v for k, v in d.items() if k != agent}

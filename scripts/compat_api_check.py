"""PettingZoo's own API tests on pz-activetrack, for the PettingZoo version installed (the
oldest and newest that pyproject admits: ``scripts/compat.sh pettingzoo-oldest`` /
``pettingzoo-newest``).

* ``pettingzoo.test.parallel_api_test`` on ``parallel_env()`` and ``api_test`` on ``env()``
  (the AEC conversion), in both action types;
* ``pettingzoo.make`` where this PettingZoo has a registry (1.27 on);
* a few hundred steps of both agents, with the global state and the MARL image options.
"""

from __future__ import annotations

import importlib.metadata

import numpy as np
import pettingzoo
from pettingzoo.test import api_test, parallel_api_test

import pz_activetrack
from pz_activetrack.envs import setups


def main() -> None:
    print("pettingzoo", importlib.metadata.version("pettingzoo"))
    for action_type in ("discrete", "continuous"):
        parallel_api_test(pz_activetrack.parallel_env(action_type=action_type, max_cycles=60), num_cycles=200)
        api_test(pz_activetrack.env(action_type=action_type, max_cycles=60), num_cycles=200)
        print(f"parallel_api_test, api_test ({action_type}): passed")
    if hasattr(pettingzoo, "make"):
        env = pettingzoo.make("parallel", pz_activetrack.ENV_ID, max_cycles=5)
        env.reset(seed=0)
        env.close()
        print(f"pettingzoo.make('parallel', {pz_activetrack.ENV_ID!r}): ok")
    else:
        print("this PettingZoo has no registry (pettingzoo.make): skipped")
    env = setups.make_parallel_env("setup1", image_dtype="float32", image_layout="chw", max_cycles=100)
    steps = 0
    for seed in range(3):
        observations, _ = env.reset(seed=seed)
        while env.agents:
            assert env.observation_space("tracker_0").contains(observations["tracker_0"])
            assert env.state_space.contains(env.state())
            actions = {agent: env.action_space(agent).sample() for agent in env.agents}
            observations, rewards, *_ = env.step(actions)
            if rewards:
                assert np.isclose(rewards["tracker_0"], -rewards["target_0"])
            steps += 1
    env.close()
    print(f"{steps} steps of both agents (float32 CHW image, state(), zero-sum rewards): ok")


if __name__ == "__main__":
    main()

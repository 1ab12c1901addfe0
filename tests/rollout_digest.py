"""Helper for the determinism tests: a seeded rollout reduced to one SHA-256 digest of
every observation, reward, termination, truncation and info.

    python tests/rollout_digest.py ACTION_TYPE SEED STEPS [SETUP]
"""

from __future__ import annotations

import hashlib
import json
import sys

import numpy as np

import pz_activetrack
from pz_activetrack.envs import setups

# ``success`` is left out of the hashed infos: it is a function of the hashed truncation and
# termination flags, and leaving it out keeps digests recorded before the key existed comparable.
DERIVED_INFO_KEYS = ("success",)


def _infos_json(infos: dict) -> bytes:
    kept = {agent: {k: v for k, v in info.items() if k not in DERIVED_INFO_KEYS} for agent, info in infos.items()}
    return json.dumps(kept, sort_keys=True).encode()


def rollout_digest(action_type: str, seed: int, steps: int, env=None, setup: str | None = None) -> str:
    own = env is None
    if env is None:
        env = (setups.make_parallel_env(setup, action_type=action_type) if setup
               else pz_activetrack.parallel_env(action_type=action_type))
    digest = hashlib.sha256()
    obs, infos = env.reset(seed=seed)
    digest.update(_infos_json(infos))
    rng = np.random.default_rng(seed + 1)
    for _ in range(steps):
        for agent in sorted(obs):
            digest.update(np.ascontiguousarray(obs[agent]).tobytes())
        if not env.agents:
            break
        actions = {}
        for agent in env.agents:
            if agent.startswith("target") or action_type == "continuous":
                high = 0.6 if agent.startswith("target") else 1.0
                actions[agent] = rng.uniform(-high, high, 2).astype(np.float32)
            else:
                actions[agent] = int(rng.integers(0, env.action_space(agent).n))
        obs, rewards, terms, truncs, infos = env.step(actions)
        for agent in sorted(rewards):
            digest.update(np.array([rewards[agent], terms[agent], truncs[agent]], np.float64).tobytes())
        digest.update(_infos_json(infos))
        digest.update(env.state().tobytes())
    if own:
        env.close()
    return digest.hexdigest()


if __name__ == "__main__":
    print(rollout_digest(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]),
                         setup=sys.argv[4] if len(sys.argv) > 4 else None))

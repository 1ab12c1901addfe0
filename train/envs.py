"""The training pipeline's environment: setup env -> vector env -> SB3 vector env.

    tracker-only ParallelEnv (pz_activetrack.envs.setups.make_env: the setup's target policy
    swapped in by PolicyAgentWrapper)
      -> [supersuit.frame_stack_v1, if frame_stack > 1]
      -> supersuit.pettingzoo_env_to_vec_env_v1 -> supersuit.concat_vec_envs_v1(..., base_class="gymnasium")
      -> SuperSuitVectorEnv (Gymnasium's same-step infos)
      -> SB3VecEnv (the fixes below)                -> [VecNormalize, if chosen]

``backend="workers"`` replaces the SuperSuit steps by :func:`pz_activetrack.make_vector_env`
(arenas in worker processes, same-step autoreset); :class:`SB3VecEnv` is the one adapter
of both. Both play the same episodes and log the same ones (tested).

Fixes for known traps of SuperSuit 3.11 + SB3 2.9, each tested in ``tests/test_train.py``:

* ``PPO(seed=...)``, ``model.set_random_seed`` and ``venv.seed`` crash on SuperSuit vector
  envs (no ``seed`` attribute). :class:`SB3VecEnv` takes the seed itself and uses it at
  the first reset; torch/NumPy are seeded by :func:`train.run.seed_everything`.
* Copies made by ``concat_vec_envs_v1`` are clones with the same RNG state, so unseeded
  they play identical episodes. The first reset passes ``seed`` down, and SuperSuit
  resets copy ``i`` with ``seed + i``: every copy plays its own episodes.
* SuperSuit's ``dones`` are uint8 when ``num_cpus <= 1``, which ``VecNormalize`` would use
  as integer indices (``returns[dones] = 0`` resets entries 0 and 1). Here ``dones`` is
  always boolean.
* SuperSuit folds truncation into ``dones`` without telling SB3, so the time limit would be
  learnt as a real end of the task (PettingZoo issue 1126). Here a truncated, not
  terminated step gets ``info["TimeLimit.truncated"] = True`` (and the
  ``terminal_observation``), which :class:`train.ppo.TrackerPPO` bootstraps from.
* At an episode's last step SuperSuit resets the env and merges the new episode's reset
  info *over* the last step's info, so the finished episode's last distance and angle
  errors would be the next episode's first. :class:`ResetInfoAside` keeps reset infos
  aside: the last step's info stays the finished episode's own.
"""

from __future__ import annotations

import numpy as np
import supersuit as ss
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from pettingzoo.utils import BaseParallelWrapper
from stable_baselines3.common.vec_env import VecEnv
from supersuit.vector.multiproc_vec import ProcConcatVec, decompress_info

from pz_activetrack.envs.setups import make_tracker_parallel_env
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.policies.targets import make_target, target_env_kwargs
from pz_activetrack.rendering import renderer
from pz_activetrack.rendering.affinity import pin_process, usable_cores
from pz_activetrack.vector.vector_env import VectorEnvOptions, make_vector_env

from .config import VEC_BACKENDS


class ResetInfoAside(BaseParallelWrapper):
    """Reset infos under the key ``"reset_info"`` (see the module docstring)."""

    def reset(self, seed: int | None = None, options: dict | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        return observations, {agent: {"reset_info": info} for agent, info in infos.items()}


class TeamSlots(BaseParallelWrapper):
    """Several trackers as constant vector-env slots (parameter sharing through SuperSuit,
    which needs every agent at every step until the episode ends).

    A tracker that leaves the episode (it lost its target) reports its termination at
    that step, as the env does; until the episode ends its slot then holds a zero
    observation with reward 0, not done, and ``info["left"] = True``; at the end every
    slot is done. :class:`train.ppo.TrackerPPO` and the training log skip ``left``
    samples, so each tracker's episode is exactly its own steps.
    """

    def reset(self, seed: int | None = None, options: dict | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        self.agents = list(self.env.possible_agents)
        self._left: set[str] = set()
        return observations, infos

    def step(self, actions: dict):
        inner = self.env.step({a: actions[a] for a in self.env.agents})
        observations, rewards, terminations, truncations, infos = (dict(d) for d in inner)
        ended = not self.env.agents
        for agent in self._left:
            observations[agent] = np.zeros_like(self.observation_space(agent).low)
            rewards[agent], infos[agent] = 0.0, {"left": True}
            terminations[agent], truncations[agent] = ended, False
        self._left |= {a for a in self.env.possible_agents if terminations.get(a) and a not in self._left}
        if ended:
            self.agents = []
        return observations, rewards, terminations, truncations, infos


class SuperSuitVectorEnv(VectorEnv):
    """SuperSuit's vector env of a PettingZoo env in Gymnasium's same-step convention.

    SuperSuit already resets an env on the step its episode ends; it returns a list of
    info dicts with the last observation as ``info["terminal_observation"]``. Here the
    infos are Gymnasium's dict of arrays, with ``final_obs`` and ``final_info`` for the
    envs that ended (the last step's info; the new episode's reset info, kept aside by
    :class:`ResetInfoAside`, is the live one), as :func:`pz_activetrack.make_vector_env`
    returns them. A team slot whose tracker left (:class:`TeamSlots`) reports its end
    without a reset, so its info stays the live one."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, venv) -> None:
        self.venv = venv
        self.num_envs = venv.num_envs
        self.single_observation_space = venv.observation_space  # SuperSuit's spaces are one env's
        self.single_action_space = venv.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.worker_pids = [proc.pid for proc in getattr(venv, "procs", [])]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        observations, infos = self.venv.reset(seed=seed, options=options)
        if isinstance(self.venv, ProcConcatVec):  # its reset returns each process's (index, info) pairs
            infos = decompress_info(self.num_envs, self.venv.idx_starts, infos)
        vector: dict = {}
        for i, info in enumerate(infos):
            vector = self._add_info(vector, info.get("reset_info", info), i)
        return observations, vector

    def step(self, actions):
        observations, rewards, terminations, truncations, infos = self.venv.step(actions)
        vector: dict = {}
        for i, info in enumerate(infos):
            if "terminal_observation" in info:  # the episode ended and SuperSuit reset the env
                info = dict(info)
                final_obs, reset_info = info.pop("terminal_observation"), info.pop("reset_info", {})
                info = {**reset_info, "final_obs": final_obs, "final_info": info}
            vector = self._add_info(vector, info, i)
        return (observations, np.asarray(rewards), np.asarray(terminations, bool), np.asarray(truncations, bool),
                vector)

    def close_extras(self, **kwargs) -> None:
        self.venv.close()


class SB3VecEnv(VecEnv):
    """The SB3 ``VecEnv`` of a same-step Gymnasium vector env: the one adapter of every
    training backend (:class:`SuperSuitVectorEnv`, :func:`pz_activetrack.make_vector_env`).

    * It seeds at the first reset (env ``i`` gets ``seed + i``): ``PPO(seed=...)``,
      ``model.set_random_seed`` and ``venv.seed`` only store the seed for that reset.
    * ``dones`` are boolean (SuperSuit's uint8 ``dones`` would be integer indices in
      ``VecNormalize``: ``returns[dones] = 0`` would reset entries 0 and 1).
    * For an env that ended, its info is the last step's with ``terminal_observation``
      and the next episode's reset info under ``reset_info``; truncated and not
      terminated, ``TimeLimit.truncated = True``, which :class:`train.ppo.TrackerPPO`
      bootstraps from (a time limit is not a real end of the task).
    * ``pin_pids``: worker processes to pin to cores after each reset (:func:`pin_to_cores`),
      since their renderer threads exist only after the first reset."""

    def __init__(self, venv: VectorEnv, seed: int | None = 0, pin_pids: list[int] | None = None) -> None:
        if venv.metadata.get("autoreset_mode") != AutoresetMode.SAME_STEP:
            raise ConfigError(f"SB3VecEnv needs a same-step vector env, got autoreset mode "
                              f"{venv.metadata.get('autoreset_mode')!r}")
        self.venv = venv
        self._pending_seed = seed
        self._pin_pids = list(pin_pids or [])
        self._actions = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    def seed(self, seed: int | None = None):
        self._pending_seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def reset(self):
        observations, infos = self.venv.reset(seed=self._pending_seed)
        self._pending_seed = None
        self.reset_infos = info_dicts(infos, self.num_envs)
        if self._pin_pids:
            pin_to_cores(self._pin_pids)
        return observations

    def step_async(self, actions) -> None:
        self._actions = actions

    def step_wait(self):
        observations, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        dicts = info_dicts(infos, self.num_envs)
        if "final_info" in infos:
            finals, ended = info_dicts(infos["final_info"], self.num_envs), infos["_final_info"]
            for i in np.flatnonzero(ended):
                dicts[i] = {**finals[i], "terminal_observation": infos["final_obs"][i], "reset_info": dicts[i]}
        for i in np.flatnonzero(truncated & ~terminated):
            dicts[i]["TimeLimit.truncated"] = True
        return observations, np.asarray(rewards, np.float32), dones, dicts

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name, indices=None):
        if attr_name == "render_mode":  # SB3 (and each of its wrappers) asks, and warns when it is missing:
            return [None] * len(self._indices(indices))  # training renders nothing but the tracker's camera
        values = self.venv.get_attr(attr_name)
        return [values[i] for i in self._indices(indices)]

    def set_attr(self, attr_name, value, indices=None) -> None:
        values = list(self.venv.get_attr(attr_name))
        for i in self._indices(indices):
            values[i] = value
        self.venv.set_attr(attr_name, values)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        results = self.venv.call(method_name, *method_args, **method_kwargs)
        return [results[i] for i in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._indices(indices)]

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


def info_dicts(infos: dict, count: int) -> list[dict]:
    """Gymnasium's vector infos (arrays with ``_key`` masks) as one dict per env, Python
    scalars; nested dicts (``final_info``) and object arrays (``final_obs``) are left out."""
    columns = {key: value.tolist() for key, value in infos.items()
               if not key.startswith("_") and isinstance(value, np.ndarray) and value.dtype != object}
    masks = {key: infos.get(f"_{key}") for key in columns}
    return [{key: column[i] for key, column in columns.items() if masks[key] is None or masks[key][i]}
            for i in range(count)]


def supersuit_vec_env(env, n_envs: int, n_cpus: int, seed: int | None, pin_workers: bool = True) -> SB3VecEnv:
    """``n_envs`` copies of the PettingZoo ``env`` (every agent a slot) through SuperSuit
    in ``n_cpus`` processes, as an SB3 ``VecEnv``."""
    vec = ss.pettingzoo_env_to_vec_env_v1(ResetInfoAside(env))
    venv = SuperSuitVectorEnv(ss.concat_vec_envs_v1(vec, n_envs, num_cpus=n_cpus, base_class="gymnasium"))
    return SB3VecEnv(venv, seed=seed, pin_pids=venv.worker_pids if pin_workers else [])


def make_vec_env(setup: str, env_kwargs: dict, n_envs: int = 1, n_cpus: int = 1, seed: int | None = 0,
                 frame_stack: int = 1, target: str | None = None, backend: str = "supersuit",
                 pin_workers: bool = True) -> SB3VecEnv:
    """The SB3 vector env of ``n_envs`` copies in ``n_cpus`` processes (see module docstring);
    ``backend="workers"``: :func:`pz_activetrack.make_vector_env`, the copies as arenas of
    worker processes (``n_cpus`` of them, or one per core for ``n_cpus`` <= 1; the same
    episodes; no frame stacking, no teams). ``pin_workers``: with several processes, pin
    each to its own core (:func:`pin_to_cores`)."""
    if backend not in VEC_BACKENDS:
        raise ConfigError(f"backend must be one of {VEC_BACKENDS}, got {backend!r}")
    if backend == "workers":
        if frame_stack > 1:
            raise ConfigError("backend='workers' runs the arenas without frame stacking")
        options = VectorEnvOptions(pin_workers=pin_workers, target=target)
        venv = make_vector_env(setup, n_envs, n_cpus if n_cpus > 1 else None, options=options, **env_kwargs)
        return SB3VecEnv(venv, seed=seed)
    if n_cpus > 1 and renderer.renderer_exists():
        raise RuntimeError(
            "SuperSuit starts its worker processes by fork, and this process already created SAPIEN's "
            "Vulkan renderer: the workers would hang. Build multi-process vector envs before any env of "
            "this process is reset (e.g. in a fresh process), or use n_cpus=1."
        )
    env_kwargs = {**env_kwargs, **target_env_kwargs(target)}
    env = make_tracker_parallel_env(setup, env_kwargs, frame_stack, target_policy=make_target(target))
    if len(env.possible_agents) > 1:  # a team of trackers sharing one policy
        env = TeamSlots(env)
    return supersuit_vec_env(env, n_envs, n_cpus, seed, pin_workers)


def pin_to_cores(pids: list[int]) -> None:
    """Pin each thread of worker process ``i`` to core ``i`` modulo the cores this
    process may use (threads the driver starts later may not inherit it: the vector env
    pins again after every reset).

    Each worker steps its env in its main thread and renders in the Vulkan driver's
    queue thread, one handing over to the other every step. Left to the scheduler, the
    threads of two workers migrate between the two cores and wait for each other; pinned,
    they step faster (docs/performance.md). Linux only; elsewhere (or if a worker has exited) nothing happens.
    """
    cores = usable_cores()
    for i, pid in enumerate(pids):
        pin_process(cores[i % len(cores)], pid)

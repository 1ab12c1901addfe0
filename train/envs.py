"""The training pipeline's environment: setup env -> SuperSuit -> SB3 vector env.

    tracker-only ParallelEnv (pz_activetrack.envs.setups.make_env: the setup's target policy
    swapped in by PolicyAgentWrapper)
      -> [supersuit.frame_stack_v1, if frame_stack > 1]
      -> supersuit.pettingzoo_env_to_vec_env_v1
      -> supersuit.concat_vec_envs_v1(..., base_class="stable_baselines3")
      -> SeededSB3VecEnv (the fixes below)          -> [VecNormalize, if chosen]

Fixes for known traps of SuperSuit 3.11 + SB3 2.9, each tested in ``tests/test_train.py``:

* ``PPO(seed=...)``, ``model.set_random_seed`` and ``venv.seed`` crash on SuperSuit vector
  envs (no ``seed`` attribute). :class:`SeededSB3VecEnv` takes the seed itself and uses
  it at the first reset; torch/NumPy are seeded by :func:`train.run.seed_everything`.
* Copies made by ``concat_vec_envs_v1`` are clones with the same RNG state, so unseeded
  they play identical episodes. The first reset passes ``seed`` down, and SuperSuit
  resets copy ``i`` with ``seed + i``: every copy plays its own episodes.
* SuperSuit's wrapper builds ``dones`` as uint8 when ``num_cpus <= 1``, which
  ``VecNormalize`` then uses as integer indices (``returns[dones] = 0`` resets entries 0
  and 1). Here ``dones`` is always boolean.
* SuperSuit folds truncation into ``dones`` without telling SB3, so the time limit is
  learnt as a real end of the task (PettingZoo issue 1126). Here a truncated, not
  terminated step gets ``info["TimeLimit.truncated"] = True`` (and SuperSuit's
  ``terminal_observation``), which :class:`train.ppo.TrackerPPO` bootstraps from.
* At an episode's last step SuperSuit resets the env and merges the new episode's reset
  info *over* the last step's info, so the finished episode's last distance and angle
  errors would be the next episode's first. :class:`ResetInfoAside` keeps reset infos
  under ``info["reset_info"]``: the last step's info stays the finished episode's own,
  as with the ``arenas`` backend (tested: both log the same episodes).
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator

import numpy as np
import supersuit as ss
from pettingzoo.utils import BaseParallelWrapper
from stable_baselines3.common.vec_env import VecEnv
from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

from pz_activetrack.envs import setups
from pz_activetrack.envs.setups import make_tracker_parallel_env
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.policies.targets import make_target, target_env_kwargs
from pz_activetrack.rendering import renderer
from pz_activetrack.rendering.affinity import pin_process, usable_cores
from pz_activetrack.vector.arenas import VectorTrackingEnv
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


class SeededSB3VecEnv(SB3VecEnvWrapper):
    """SuperSuit's SB3 adapter with seeding, boolean dones and truncation infos."""

    def __init__(self, venv, seed: int | None = None, pin_pids: list[int] | None = None) -> None:
        super().__init__(venv)
        self._pending_seed = seed
        self._pin_pids = pin_pids or []  # worker processes to pin to cores after each reset

    def seed(self, seed: int | None = None):
        """Store the seed for the next reset (SB3's VecEnv convention)."""
        self._pending_seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def get_attr(self, attr_name: str, indices=None) -> list:
        if attr_name == "render_mode":  # SB3 (and each of its wrappers) asks, and warns when it is missing:
            return [None] * self.num_envs  # training renders nothing but the tracker's camera
        return super().get_attr(attr_name, indices)

    def reset(self, seed: int | None = None, options=None):
        seed = self._pending_seed if seed is None else seed
        self._pending_seed = None
        observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
        if self._pin_pids:  # after the workers' first reset their renderer threads exist
            pin_to_cores(self._pin_pids)
        return observations

    def step_wait(self):
        observations, rewards, terminations, truncations, infos = self.venv.step_wait()
        terminations = np.asarray(terminations, dtype=bool)
        truncations = np.asarray(truncations, dtype=bool)
        dones = terminations | truncations
        for i in range(len(dones)):
            if truncations[i] and not terminations[i]:
                infos[i]["TimeLimit.truncated"] = True
        return observations, np.asarray(rewards, np.float32), dones, infos


class _SeededVecEnv(VecEnv):
    """What the SB3 adapters of this module's vector envs share: seed at the first reset
    (env ``i`` gets ``seed + i``, as SuperSuit's copy ``i``), the reset infos kept for SB3,
    close, and SB3's ``indices`` convention. Subclasses convert the step results."""

    def __init__(self, venv, seed: int | None = 0) -> None:
        self.venv = venv
        self._pending_seed = seed
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    def seed(self, seed: int | None = None):
        self._pending_seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def reset(self):
        observations, infos = self.venv.reset(seed=self._pending_seed)
        self._pending_seed = None
        self.reset_infos = self._reset_infos(infos)
        return observations

    def _reset_infos(self, infos):
        return infos

    def close(self) -> None:
        self.venv.close()

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._indices(indices)]

    def _indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices


class ArenaSB3VecEnv(_SeededVecEnv):
    """:class:`pz_activetrack.vector.arenas.VectorTrackingEnv` (N arenas in this process) as an
    SB3 ``VecEnv``, with the same conventions as :class:`SeededSB3VecEnv`: seed at the
    first reset (arena ``i`` gets ``seed + i``, as SuperSuit's copy ``i``), boolean
    dones, ``terminal_observation`` and ``TimeLimit.truncated`` in the infos."""

    def __init__(self, venv, seed: int | None = 0) -> None:
        super().__init__(venv, seed)
        self._actions = None

    def step_async(self, actions) -> None:
        self._actions = actions

    def step_wait(self):
        observations, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        for i, info in enumerate(infos):
            if "final_observation" in info:
                info["terminal_observation"] = info.pop("final_observation")
                info.pop("final_info", None)
                if truncated[i] and not terminated[i]:
                    info["TimeLimit.truncated"] = True
        return observations, rewards.astype(np.float32), terminated | truncated, infos

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.venv.envs[i], attr_name) for i in self._indices(indices)]

    def set_attr(self, attr_name, value, indices=None) -> None:
        for i in self._indices(indices):
            setattr(self.venv.envs[i], attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        return [getattr(self.venv.envs[i], method_name)(*method_args, **method_kwargs)
                for i in self._indices(indices)]


class WorkerSB3VecEnv(_SeededVecEnv):
    """:class:`pz_activetrack.vector.vector_env.TrackingVectorEnv` (arenas in worker processes,
    results in shared memory) as an SB3 ``VecEnv``, with the conventions of
    :class:`ArenaSB3VecEnv`: seed at the first reset (env ``i`` gets ``seed + i``),
    boolean dones, and for an env that ended its last step's info with
    ``terminal_observation``, ``TimeLimit.truncated`` (truncated, not terminated) and the
    next episode's reset info under ``reset_info``."""

    def _reset_infos(self, infos):
        return _info_dicts(infos, self.num_envs)

    def step_async(self, actions) -> None:
        self.venv.step_async(actions)

    def step_wait(self):
        observations, rewards, terminated, truncated, infos = self.venv.step_wait()
        dones = terminated | truncated
        dicts = _info_dicts(infos, self.num_envs)
        if dones.any():
            finals = _info_dicts(infos["final_info"], self.num_envs)
            for i in np.flatnonzero(dones):
                dicts[i] = {**finals[i], "terminal_observation": infos["final_obs"][i], "reset_info": dicts[i]}
                if truncated[i] and not terminated[i]:
                    dicts[i]["TimeLimit.truncated"] = True
        return observations, rewards.astype(np.float32), dones, dicts

    def get_attr(self, attr_name, indices=None):
        return list(self.venv.call_envs(self._indices(indices), attr_name))

    def set_attr(self, attr_name, value, indices=None) -> None:
        values = list(self.venv.get_attr(attr_name))
        for i in self._indices(indices):
            values[i] = value
        self.venv.set_attr(attr_name, values)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        return list(self.venv.call_envs(self._indices(indices), method_name, *method_args, **method_kwargs))


def _info_dicts(infos: dict, count: int) -> list[dict]:
    """Gymnasium's vector infos (arrays with ``_key`` masks) as one dict per env, Python scalars."""
    columns = {key: value.tolist() for key, value in infos.items()
               if not key.startswith("_") and isinstance(value, np.ndarray) and value.dtype != object}
    masks = {key: infos.get(f"_{key}") for key in columns}
    return [{key: column[i] for key, column in columns.items() if masks[key] is None or masks[key][i]}
            for i in range(count)]


def make_vec_env(setup: str, env_kwargs: dict, n_envs: int = 1, n_cpus: int = 1, seed: int | None = 0,
                 frame_stack: int = 1, target: str | None = None, backend: str = "supersuit",
                 pin_workers: bool = True):
    """The SB3 vector env of ``n_envs`` copies in ``n_cpus`` processes (see module docstring);
    ``backend="arenas"``: the copies as arenas of one :class:`VectorTrackingEnv` in this
    process (same episodes as SuperSuit's copies, renders overlapped; no frame stacking);
    ``backend="workers"``: :func:`pz_activetrack.make_vector_env`, the copies as arenas of
    worker processes (``n_cpus`` of them, or one per core for ``n_cpus`` <= 1; same
    episodes; no frame stacking). ``pin_workers``: with several processes, pin each to its
    own core (:func:`pin_to_cores`)."""
    if backend == "workers":
        if frame_stack > 1:
            raise ConfigError("backend='workers' runs the arenas without frame stacking")
        options = VectorEnvOptions(pin_workers=pin_workers, target=target)
        venv = make_vector_env(setup, n_envs, n_cpus if n_cpus > 1 else None, options=options, **env_kwargs)
        return WorkerSB3VecEnv(venv, seed=seed)
    if backend == "arenas":
        if setups.env_kwargs(setup, **env_kwargs).get("n_trackers", 1) > 1:
            raise ConfigError("backend='arenas' runs one tracker per arena; train teams with backend='supersuit'")
        if frame_stack > 1 or n_cpus > 1:
            raise ValueError("backend='arenas' runs all arenas in this process, without frame stacking")
        env_kwargs = {**env_kwargs, **target_env_kwargs(target)}
        policies = None if target is None else [make_target(target) for _ in range(n_envs)]
        return ArenaSB3VecEnv(VectorTrackingEnv(setup, n_envs, seed, target_policies=policies, **env_kwargs),
                              seed=seed)
    if backend not in VEC_BACKENDS:
        raise ValueError(f"backend must be one of {VEC_BACKENDS}, got {backend!r}")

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
    vec = ss.pettingzoo_env_to_vec_env_v1(ResetInfoAside(env))
    with without_render_mode_warning():  # SuperSuit's own SB3 wrapper (replaced below) asks for it
        sb3 = ss.concat_vec_envs_v1(vec, n_envs, num_cpus=n_cpus, base_class="stable_baselines3")
    pids = [proc.pid for proc in getattr(sb3.venv, "procs", [])] if pin_workers else []
    return SeededSB3VecEnv(sb3.venv, seed=seed, pin_pids=pids)


@contextlib.contextmanager
def without_render_mode_warning() -> Iterator[None]:
    """For SuperSuit's SB3 wrapper: SB3's ``VecEnv`` asks its env for ``render_mode``, which
    SuperSuit's vector env of a PettingZoo env does not forward, and warns that it takes
    None, which is right (see :meth:`SeededSB3VecEnv.get_attr`)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The `render_mode` attribute is not defined", category=UserWarning)
        yield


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

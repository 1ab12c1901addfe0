"""The tracker-only env as a Gymnasium vector env, in worker processes: ``make_vector_env``.

>>> import pz_activetrack
>>> envs = pz_activetrack.make_vector_env("setup1", num_envs=8)     # 2 workers x 4 arenas on 2 cores
>>> obs, infos = envs.reset(seed=0)                  # obs: (8, 64, 64, 3) uint8
>>> obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())
>>> envs.close()

Sub-env ``i`` is the tracker of ``pz_activetrack.envs.setups.make_env(setup, **env_kwargs)``,
the setup's scripted target driving ``target_0``. It plays exactly the episodes of that
env reset with ``seed + i`` (with ``reset(seed=seed)``; or ``seed[i]`` for a list), then
of its autoresets with no seed, whatever the number of workers (tested).

**Autoreset: same-step** (``metadata["autoreset_mode"] == AutoresetMode.SAME_STEP``),
as Gymnasium's ``SyncVectorEnv(..., autoreset_mode="SameStep")`` does it. When sub-env
``i`` ends (``terminations[i] or truncations[i]``) it is reset (with no seed) within the
same ``step``, and that step returns for it:

* ``obs[i]``: the *first* observation of its next episode, to act on;
* ``rewards[i]``, ``terminations[i]``, ``truncations[i]``: the last step's;
* ``infos[key][i]``: the next episode's reset info;
* ``infos["final_obs"][i]``: the last frame of the episode that ended (an object array,
  ``None`` for the others; mask ``infos["_final_obs"]``);
* ``infos["final_info"][key][i]``: the last step's info (``infos["final_info"]["_key"]``
  and ``infos["_final_info"]`` mark the envs that ended).

Same-step rather than Gymnasium's default next-step mode: no step is spent on a reset
that ignores its action, every observation returned is one to act on (which the
asynchronous mode below needs), and it is what SB3's vector envs do (``train.envs``).

Infos follow Gymnasium's vector convention: a dict of arrays, one entry per sub-env,
each key ``k`` with its mask ``_k``; the keys are the tracker's info
(:data:`pz_activetrack.envs.observations.INFO_FIELDS`), floats as float64, integers as int64.

**Throughput.** Worker ``w`` holds a contiguous block of sub-envs as arenas of one
:class:`pz_activetrack.vector.arenas.ArenaBatch` (their renders overlap its Python
work) and writes frames, rewards, end flags and infos straight into one block of shared
memory (:mod:`pz_activetrack.vector.shared_batch`); only the actions and a short reply cross
its pipe. Workers are pinned one to a core by default and run under ``SCHED_BATCH``, so
that waking one does not stop the parent from waking the next (:mod:`pz_activetrack.rendering.affinity`).
The defaults and their measurements: docs/performance.md.

**Asynchronous mode** (EnvPool style), for learners that act on whichever envs are ready::

    obs, infos = envs.reset(seed=0)
    env_ids = np.arange(envs.num_envs)
    while True:
        envs.send(policy(obs), env_ids)         # step these envs, actions[k] for env_ids[k]
        obs, rewards, terminations, truncations, infos, env_ids = envs.recv()

``recv()`` returns the first ``batch_size`` envs (:class:`VectorEnvOptions`) whose step is
done, as whole workers (so ``batch_size`` is a multiple of the envs per worker), with
their ids; arrays and infos are over those envs, in that order. ``send`` takes the ids of
whole workers that are not stepping. ``step_async(actions)`` / ``step_wait()`` step all
envs and return them in order, as ``step`` does.

**Processes.** Workers are started with ``"spawn"`` by default: SAPIEN's renderer hangs
in a forked child of a process that has rendered. A spawned child normally imports the
parent's ``__main__`` module first (so scripts need an ``if __name__ == "__main__":``
guard, and a training script would import torch into every worker); the workers need
nothing from it, so it is hidden from them while they start (:func:`_without_main`).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import sys
import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait
from multiprocessing.reduction import ForkingPickler
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..envs import setups
from ..exceptions import ConfigError, EpisodeStateError
from ..policies.targets import target_env_kwargs
from ..rendering import awake, renderer
from ..rendering.affinity import usable_cores
from ..sim.scene import TRACKER
from .arenas import require_one_pair
from .shared_batch import BatchLayout, info_dtypes
from .worker import OK, STEP, WorkerSpec, run_worker

START_METHODS = ("spawn", "forkserver", "fork")
CLOSE_TIMEOUT_S = 10.0


@dataclass(frozen=True)
class VectorEnvOptions:
    """How :func:`make_vector_env` runs its sub-envs (defaults: docs/performance.md)."""

    pin_workers: bool = True
    """pin worker ``w`` (all its threads) to core ``w`` modulo the cores this process may use"""
    batch_scheduling: bool = True
    """run the workers under Linux's ``SCHED_BATCH`` policy, so that a worker woken by its
    actions does not preempt the parent before it has sent the others theirs
    (:func:`pz_activetrack.rendering.affinity.batch_scheduling`)"""
    batch_size: int | None = None
    """envs returned by :meth:`TrackingVectorEnv.recv` (None: all); a multiple of the envs per worker"""
    start_method: str = "spawn"
    """multiprocessing start method; "fork" only while this process has no renderer"""
    keep_cores_awake: bool | None = None
    """helpers keep each worker's core from going idle while it steps (:mod:`pz_activetrack.rendering.awake`);
    None: as ``PZ_ACTIVETRACK_KEEP_CORES_AWAKE`` says (off when unset)"""
    copy_observations: bool = True
    """return observations as a copy; False: a view of shared memory that the next step overwrites"""
    target: str | None = None
    """the target policy as a pz_activetrack.policies.targets spec (None: the setup's own)"""

    def __post_init__(self) -> None:
        if self.start_method not in START_METHODS:
            raise ConfigError(f"start_method must be one of {START_METHODS}, got {self.start_method!r}")
        if self.batch_size is not None and (not isinstance(self.batch_size, int) or self.batch_size < 1):
            raise ConfigError(f"batch_size must be None or an int >= 1, got {self.batch_size!r}")


def default_num_workers(num_envs: int) -> int:
    """One worker per core this process may use, at most one per env."""
    return max(1, min(num_envs, len(usable_cores())))


def make_vector_env(setup: str = "setup1", num_envs: int = 8, num_workers: int | None = None, *,
                    options: VectorEnvOptions | None = None, **env_kwargs: Any) -> TrackingVectorEnv:
    """``num_envs`` tracker-only envs of ``setup`` in ``num_workers`` processes (default
    :func:`default_num_workers`) as a Gymnasium vector env (module docstring); ``env_kwargs``
    are :class:`pz_activetrack.config.EnvConfig` fields, as for ``setups.make_env``."""
    return TrackingVectorEnv(setup, num_envs, num_workers, options or VectorEnvOptions(), env_kwargs)


class TrackingVectorEnv(VectorEnv):
    """Sub-envs in worker processes, results in shared memory (see the module docstring)."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, setup: str, num_envs: int, num_workers: int | None, options: VectorEnvOptions,
                 env_kwargs: dict) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ConfigError(f"num_envs must be an int >= 1, got {num_envs!r}")
        num_workers = default_num_workers(num_envs) if num_workers is None else num_workers
        if not isinstance(num_workers, int) or not 1 <= num_workers <= num_envs:
            raise ConfigError(f"num_workers must be an int in [1, num_envs={num_envs}], got {num_workers!r}")
        if env_kwargs.get("render_mode") is not None:
            raise ConfigError("the vector env does not render (its workers have no display); drop render_mode")
        if options.start_method == "fork" and renderer.renderer_exists():
            raise RuntimeError("this process has created SAPIEN's renderer, and a forked worker would hang in "
                               "Vulkan; use start_method='spawn' or 'forkserver'")
        self.closed = True  # until the workers run (close() is safe on a half-built env)
        self.options = options
        self.num_envs = num_envs
        env_kwargs = {**env_kwargs, **target_env_kwargs(options.target)}
        probe = setups.make_parallel_env(setup, **env_kwargs)  # checks the kwargs; builds no scene
        require_one_pair(probe)
        self.single_observation_space = probe.observation_space(TRACKER)
        self.single_action_space = probe.action_space(TRACKER)
        probe.close()
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

        sizes = [len(part) for part in np.array_split(np.arange(num_envs), num_workers)]
        self._bounds = [(sum(sizes[:w]), sum(sizes[:w + 1])) for w in range(num_workers)]
        self._worker_of = np.repeat(np.arange(num_workers), sizes)
        self.batch_size = num_envs if options.batch_size is None else options.batch_size
        if self.batch_size != num_envs and (len(set(sizes)) > 1 or self.batch_size % sizes[0]):
            raise ConfigError(f"batch_size={self.batch_size} must be num_envs or a multiple of the envs per worker "
                              f"({sizes[0]}, with num_envs a multiple of num_workers)")
        if self.batch_size > num_envs:
            raise ConfigError(f"batch_size={self.batch_size} exceeds num_envs={num_envs}")

        context = mp.get_context(options.start_method)
        discrete = isinstance(self.single_action_space, spaces.Discrete)
        self._action_kinds = "iu" if discrete else "f"  # the action arrays that go through the block
        layout = BatchLayout(num_envs, tuple(self.single_observation_space.shape), info_dtypes(),
                             tuple(self.single_action_space.shape), "<i8" if discrete else "<f8")
        self._block = layout.allocate(context)
        self._views = layout.views(self._block)
        self._info_keys = [key for key, _ in layout.info_fields]
        cores = usable_cores()
        keep_awake = awake.requested() if options.keep_cores_awake is None else options.keep_cores_awake
        self.keeps_cores_awake = keep_awake
        self._conns, self._procs = [], []
        self._busy: set[int] = set()  # workers stepping
        self._ready: list[int] = []  # workers whose results recv() has not returned, in arrival order
        self._needs_reset = True
        self.closed = False
        try:
            for w, (start, stop) in enumerate(self._bounds):
                spec = WorkerSpec(setup, env_kwargs, options.target, start, stop,
                                  cores[w % len(cores)] if options.pin_workers else None,
                                  options.batch_scheduling, keep_awake, layout)
                parent_end, child_end = context.Pipe()
                proc = context.Process(target=run_worker, args=(spec, self._block, child_end), daemon=True,
                                       name=f"pz_activetrack-worker-{w}")
                with _without_main():
                    proc.start()
                child_end.close()
                self._conns.append(parent_end)
                self._procs.append(proc)
            self._busy = set(range(num_workers))
            self._wait_for(list(range(num_workers)))  # each worker's first reply: its arenas are built
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        """Reset every sub-env: env ``i`` with ``seed + i`` (or ``seed[i]``); returns ``(obs, infos)``.
        Steps still in flight are waited for and dropped."""
        self._check_open()
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = [None if s is None else int(s) for s in seed]
            if len(seeds) != self.num_envs:
                raise ValueError(f"need one seed per env ({self.num_envs}), got {len(seeds)}")
        self._drain()
        for w, (start, stop) in enumerate(self._bounds):
            self._conns[w].send(("reset", seeds[start:stop], options))
            self._busy.add(w)
        self._needs_reset = True
        self._wait_for(list(range(len(self._bounds))))
        self._ready.clear()
        self._needs_reset = False
        obs, _, _, _, infos = self._gather(None)
        return obs, infos

    def step(self, actions):
        """One step of every sub-env; ended ones reset in the same step (module docstring)."""
        self.step_async(actions)
        return self.step_wait()

    def step_async(self, actions) -> None:
        """Start a step of every sub-env; :meth:`step_wait` returns it."""
        self.send(actions)

    def step_wait(self):
        """The step started by :meth:`step_async`: ``(obs, rewards, terminations, truncations, infos)``."""
        if self._busy != set(range(len(self._bounds))) or self._ready:
            raise EpisodeStateError("step_wait() needs a step_async() of all envs and no recv() pending")
        self._wait_for(sorted(self._busy))
        self._ready.clear()
        return self._gather(None)

    # ------------------------------------------------------------------ asynchronous API
    def send(self, actions, env_ids=None) -> None:
        """Start a step of the envs ``env_ids`` (all by default), ``actions[k]`` for ``env_ids[k]``;
        the ids must cover whole workers that are not stepping and whose results were returned."""
        self._check_open()
        if self._needs_reset:
            raise EpisodeStateError("call reset() before stepping (first use, or after an error in a worker)")
        if env_ids is None:  # every env, in order: no ids to check
            if len(actions) != self.num_envs:
                raise ValueError(f"need one action per env ({self.num_envs}), got {len(actions)}")
            picks = {w: slice(start, stop) for w, (start, stop) in enumerate(self._bounds)}
        else:
            ids = np.asarray(env_ids, dtype=np.int64).reshape(-1)
            if len(actions) != len(ids):
                raise ValueError(f"need one action per env id ({len(ids)}), got {len(actions)}")
            if len(np.unique(ids)) != len(ids) or ids.min(initial=0) < 0 or ids.max(initial=0) >= self.num_envs:
                raise ValueError(f"env_ids must be distinct ids in [0, {self.num_envs}), got {ids.tolist()}")
            position = np.full(self.num_envs, -1)
            position[ids] = np.arange(len(ids))
            picks = {}
            for w in sorted(set(self._worker_of[ids].tolist())):
                start, stop = self._bounds[w]
                if (position[start:stop] < 0).any():
                    raise ValueError(f"env_ids must name every env of a worker (worker {w}: envs {start}-{stop - 1})")
                picks[w] = position[start:stop]
        for w in picks:
            if w in self._busy or w in self._ready:
                start, stop = self._bounds[w]
                raise EpisodeStateError(f"envs {start}-{stop - 1} are still stepping or not yet returned by recv()")
        through_block = self._fits_block(actions)
        for w, pick in picks.items():
            if through_block:
                self._views.actions[slice(*self._bounds[w])] = actions[pick]
                self._conns[w].send_bytes(STEP)
            else:
                local = actions[pick] if isinstance(actions, np.ndarray) or isinstance(pick, slice) else [
                    actions[k] for k in pick]
                self._conns[w].send(("step", local))
            self._busy.add(w)

    def _fits_block(self, actions) -> bool:
        """Whether ``actions`` can go through the shared block unchanged: an array of actions
        of the space's shape whose dtype casts to the block's exactly, integers for a Discrete
        space and floats for a Box (anything else goes to the worker as it is, where the env
        checks it as a single env would)."""
        block = self._views.actions
        return (isinstance(actions, np.ndarray) and actions.dtype.kind in self._action_kinds
                and actions.shape[1:] == block.shape[1:] and actions.ndim == block.ndim
                and np.can_cast(actions.dtype, block.dtype, "safe"))

    def recv(self):
        """The first ``batch_size`` envs whose step is done:
        ``(obs, rewards, terminations, truncations, infos, env_ids)``."""
        self._check_open()
        in_flight = sum(self._size(w) for w in self._busy | set(self._ready))
        if in_flight < self.batch_size:
            raise EpisodeStateError(f"recv() needs {self.batch_size} envs stepping, {in_flight} are; send() first")
        while sum(self._size(w) for w in self._ready) < self.batch_size:
            self._receive(wait([self._conns[w] for w in sorted(self._busy)]))
        taken, count = [], 0
        while count < self.batch_size:
            w = self._ready.pop(0)
            taken.append(w)
            count += self._size(w)
        ids = np.concatenate([np.arange(*self._bounds[w]) for w in taken])
        return (*self._gather(ids), ids)

    # ------------------------------------------------------------------ attributes of the sub-envs
    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple:
        """Call method ``name`` (or read attribute ``name``) of every sub-env's
        :class:`pz_activetrack.envs.env.ActiveTrackingEnv`, in the workers."""
        return self.call_envs(range(self.num_envs), name, *args, **kwargs)

    def call_envs(self, env_ids, name: str, *args: Any, **kwargs: Any) -> tuple:
        """:meth:`call` on the sub-envs ``env_ids`` only, results in that order."""
        self._check_idle()
        ids = [int(i) for i in env_ids]
        results = {}
        for w, (start, stop) in enumerate(self._bounds):
            mine = [i for i in ids if start <= i < stop]
            if mine:
                self._conns[w].send(("call", name, args, kwargs, [i - start for i in mine]))
                self._busy.add(w)
                results.update(zip(mine, self._wait_for([w])[w], strict=True))
        return tuple(results[i] for i in ids)

    def get_attr(self, name: str) -> tuple:
        return self.call(name)

    def set_attr(self, name: str, values: Any) -> None:
        """Set attribute ``name`` of every sub-env's env: ``values[i]`` for env ``i``, or ``values`` for all."""
        self._check_idle()
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"need one value per env ({self.num_envs}), got {len(values)}")
        for w, (start, stop) in enumerate(self._bounds):
            self._conns[w].send(("set_attr", name, list(values[start:stop])))
            self._busy.add(w)
        self._wait_for(list(range(len(self._bounds))))

    # ------------------------------------------------------------------ lifecycle
    @property
    def num_workers(self) -> int:
        return len(self._bounds)

    @property
    def worker_pids(self) -> list[int]:
        return [proc.pid for proc in self._procs]

    def close_extras(self, **kwargs: Any) -> None:
        for w, conn in enumerate(self._conns):
            try:
                if w in self._busy:  # let a step in flight finish first
                    conn.poll(CLOSE_TIMEOUT_S) and conn.recv_bytes()
                conn.send(("close",))
                conn.poll(CLOSE_TIMEOUT_S) and conn.recv_bytes()
            except (OSError, EOFError):
                pass  # the worker has gone already
        for proc in self._procs:
            proc.join(CLOSE_TIMEOUT_S)
            if proc.is_alive():
                proc.terminate()
                proc.join()
        for conn in self._conns:
            conn.close()
        self._busy.clear()
        self._ready.clear()

    def close(self, **kwargs: Any) -> None:
        if not self.closed:
            self.close_extras(**kwargs)
            self.closed = True

    def __del__(self) -> None:
        if not getattr(self, "closed", True):
            try:
                self.close()
            except Exception:  # noqa: BLE001 - at interpreter exit the pipes may be gone already
                pass

    def __repr__(self) -> str:
        return (f"TrackingVectorEnv(num_envs={self.num_envs}, num_workers={self.num_workers}, "
                f"batch_size={self.batch_size}, autoreset=SameStep)")

    # ------------------------------------------------------------------ helpers
    def _size(self, w: int) -> int:
        start, stop = self._bounds[w]
        return stop - start

    def _check_open(self) -> None:
        if self.closed:
            raise EpisodeStateError("the vector env is closed")

    def _check_idle(self) -> None:
        self._check_open()
        if self._busy:
            raise EpisodeStateError("envs are still stepping; recv() or step_wait() first")

    def _receive(self, conns) -> dict[int, Any]:
        """Replies of the workers behind ``conns``; a worker's error is raised once all
        have answered (the env then needs a reset)."""
        payloads, error = {}, None
        for conn in conns:
            w = self._conns.index(conn)
            try:
                raw = conn.recv_bytes()
                reply = _OK_REPLY if raw == OK else ForkingPickler.loads(raw)
            except (EOFError, OSError):
                reply = ("error", RuntimeError(f"worker {w} (pid {self._procs[w].pid}) died"), "")
            self._busy.discard(w)
            if reply[0] == "ok":
                payloads[w] = reply[1]
                self._ready.append(w)
            elif error is None:
                error = (w, reply[1], reply[2])
        if error is not None:
            self._needs_reset = True
            self._drain()
            w, exc, text = error
            exc.add_note(f"in worker {w} of the vector env (envs {self._bounds[w][0]}-{self._bounds[w][1] - 1}):\n"
                         f"{text}")
            raise exc
        return payloads

    def _wait_for(self, workers: list[int]) -> dict[int, Any]:
        """Every reply of ``workers``, read in turn: all of them are needed, so blocking on
        each one after another ends when the last arrives, as a selector's loop would, at
        less cost per step."""
        payloads = self._receive([self._conns[w] for w in workers])
        for w in workers:
            self._ready.remove(w)
        return payloads

    def _drain(self) -> None:
        """Wait for every step in flight and drop its results (errors included)."""
        for w in sorted(self._busy):
            try:
                self._conns[w].recv_bytes()  # an OK or a pickled reply: dropped either way
            except (EOFError, OSError):
                pass
        self._busy.clear()
        self._ready.clear()

    def _gather(self, ids: np.ndarray | None):
        """Step results of envs ``ids`` (None: all, in order) from shared memory, infos
        in Gymnasium's vector convention."""
        v = self._views
        pick = slice(None) if ids is None else ids
        count = self.num_envs if ids is None else len(ids)
        obs = v.obs[pick]
        if self.options.copy_observations and ids is None:
            obs = obs.copy()  # (fancy indexing copies already)
        rewards, terminated, truncated = v.rewards[pick].copy(), v.terminated[pick].copy(), v.truncated[pick].copy()
        every = np.ones(count, bool)
        infos: dict[str, Any] = {}
        for key in self._info_keys:
            infos[key], infos[f"_{key}"] = v.info[key][pick].copy(), every.copy()
        ended = terminated | truncated
        if ended.any():
            final_obs = np.full(count, None, dtype=object)
            rows = np.arange(self.num_envs)[pick]
            for k in np.flatnonzero(ended):
                final_obs[k] = v.final_obs[rows[k]].copy()
            final_info: dict[str, Any] = {}
            for key in self._info_keys:
                final_info[key] = np.where(ended, v.final_info[key][pick], 0).astype(v.final_info[key].dtype)
                final_info[f"_{key}"] = ended.copy()
            infos["final_obs"], infos["_final_obs"] = final_obs, ended.copy()
            infos["final_info"], infos["_final_info"] = final_info, ended.copy()
        return obs, rewards, terminated, truncated, infos


_OK_REPLY = ("ok", None)
_MAIN_LOCK = threading.Lock()


@contextlib.contextmanager
def _without_main() -> Iterator[None]:
    """Hide the ``__main__`` module's spec and file while a worker starts, so that the
    spawned child does not import it (``multiprocessing.spawn.get_preparation_data``
    names it only through these two): the worker's target lives in
    :mod:`pz_activetrack.vector.worker`, and the parent's script may import torch or run
    unguarded code. The child gets everything else (``sys.path``, the working folder)."""
    main = sys.modules["__main__"]
    with _MAIN_LOCK:
        saved = {name: main.__dict__[name] for name in ("__spec__", "__file__") if name in main.__dict__}
        main.__spec__ = None
        main.__dict__.pop("__file__", None)
        try:
            yield
        finally:
            main.__dict__.pop("__spec__", None)
            main.__dict__.update(saved)

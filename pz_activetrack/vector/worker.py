"""A worker process of :class:`pz_activetrack.vector.vector_env.TrackingVectorEnv`.

Each worker holds the arenas ``[start, stop)`` of the vector as one
:class:`pz_activetrack.vector.arenas.ArenaBatch` (their renders overlap), writes every
result into the shared block (:mod:`pz_activetrack.vector.shared_batch`) and answers on its
pipe with a short reply. Messages, parent -> worker:

* the bytes :data:`STEP`: one step of every arena, with the actions the parent wrote into
  the block's ``actions`` rows (the common case: an action array of the space's kind);
* ``("reset", seeds, options)``: reset arena ``j`` with ``seeds[j]``;
* ``("step", actions)``: one step of every arena, ``actions[j]`` for arena ``j`` (actions
  that are not such an array, so that the env checks them as they are);
* ``("call", name, args, kwargs, arenas)``: call ``name`` (or read it) on those arenas' envs;
* ``("set_attr", name, values)``: set attribute ``name`` of arena ``j``'s env to ``values[j]``;
* ``("close",)``.

Replies: the bytes :data:`OK` to a :data:`STEP`, ``("ok", payload)`` to the others
(``None`` for reset and step: the results are in the block), or ``("error", exception,
traceback text)``. The bytes messages skip pickling at both ends: the parent shares a core
with a worker, so its time per step delays the whole synchronous step (docs/performance.md,
"The parent's share of the cores"). Pickles start with byte 0x80, so the two kinds cannot
be confused. The first reply, ``("ok", None)`` or an
error, says whether the arenas could be built.
"""

from __future__ import annotations

import os
import signal
import traceback
from dataclasses import dataclass
from multiprocessing.reduction import ForkingPickler

from ..exceptions import NoRenderingDeviceError
from ..policies.targets import make_target
from ..rendering.affinity import batch_scheduling, pin_process
from ..rendering.awake import KEEP_AWAKE_ENV
from ..rendering.renderer import get_renderer
from .arenas import ArenaBatch
from .shared_batch import BatchLayout, BatchViews

# torch's OpenMP threads spin while waiting and starve the render thread on small
# machines; a learned target (pz_activetrack.policies.sb3.SB3Policy) brings torch in.
OMP_WAIT_POLICY = ("OMP_WAIT_POLICY", "PASSIVE")

STEP = b"step"  # parent -> worker: step with the actions in the block
OK = b"ok"  # worker -> parent: that step's results are in the block


@dataclass(frozen=True)
class WorkerSpec:
    """What a worker builds: arenas ``[start, stop)`` of the vector env."""

    setup: str
    env_kwargs: dict
    target: str | None  # a pz_activetrack.policies.targets spec; None: the setup's own target
    start: int
    stop: int
    core: int | None  # pin the worker to this core (None: let the scheduler place it)
    batch_scheduling: bool  # run under SCHED_BATCH (affinity.batch_scheduling)
    keep_cores_awake: bool  # helpers keep the worker's core awake while it steps (pz_activetrack.rendering.awake)
    layout: BatchLayout


def run_worker(spec: WorkerSpec, block, conn) -> None:
    """The worker's main loop (the target of its ``multiprocessing.Process``)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: it closes the workers
    os.environ.setdefault(*OMP_WAIT_POLICY)
    if spec.core is not None:
        pin_process(spec.core)  # before the renderer exists, so that its thread inherits the core
    if spec.batch_scheduling:
        batch_scheduling()  # before the renderer exists, so that its thread inherits the policy
    # the renderer starts the helpers, on the cores left to this process (its own when pinned)
    os.environ[KEEP_AWAKE_ENV] = "1" if spec.keep_cores_awake else "0"
    try:
        views = spec.layout.views(block).rows(spec.start, spec.stop)
        count = spec.stop - spec.start
        policies = [make_target(spec.target) for _ in range(count)]  # None each: the setup's own target
        venv = ArenaBatch(spec.setup, count, seed=None, target_policies=None if None in policies else policies,
                          **spec.env_kwargs)
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
        _send_error(conn, exc)
        return
    conn.send(("ok", None))
    try:
        _warm_up()
        _serve(venv, views, conn)
    finally:
        venv.close()
        conn.close()


def _warm_up() -> None:
    """Create the renderer (seconds of shader compilation) now, while the parent goes on
    until its first reset; a missing device is reported by that reset."""
    try:
        get_renderer()
    except NoRenderingDeviceError:
        pass


def _serve(venv: ArenaBatch, views: BatchViews, conn) -> None:
    while True:
        try:
            raw = conn.recv_bytes()
        except (EOFError, OSError):  # the parent has gone
            return
        if raw == STEP:
            try:
                _step(venv, views, views.actions.copy())  # a copy: the parent writes the next step's there
            except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
                _send_error(conn, exc)
            else:
                conn.send_bytes(OK)
            continue
        message = ForkingPickler.loads(raw)
        command, args = message[0], message[1:]
        if command == "close":
            conn.send(("ok", None))
            return
        try:
            payload = _HANDLERS[command](venv, views, *args)
        except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
            _send_error(conn, exc)
        else:
            conn.send(("ok", payload))


def _step(venv: ArenaBatch, views: BatchViews, actions) -> None:
    _, rewards, terminated, truncated, infos = venv.step(actions, out=views.obs)
    views.rewards[:] = rewards
    views.terminated[:] = terminated
    views.truncated[:] = truncated
    for j, info in enumerate(infos):
        if "final_obs" in info:  # ended this step; obs[j] already starts the next episode
            views.final_obs[j] = info.pop("final_obs")
            _write_info(views.final_info, j, info.pop("final_info"))
        _write_info(views.info, j, info)


def _reset(venv: ArenaBatch, views: BatchViews, seeds: list, options: dict | None) -> None:
    _, infos = venv.reset(seeds, options, out=views.obs)
    views.rewards[:] = 0.0
    views.terminated[:] = False
    views.truncated[:] = False
    for j, info in enumerate(infos):
        _write_info(views.info, j, info)


def _call(venv: ArenaBatch, views: BatchViews, name: str, args: tuple, kwargs: dict,
          arenas: list[int]) -> list:
    results = []
    for j in arenas:
        value = getattr(venv.envs[j], name)
        results.append(value(*args, **kwargs) if callable(value) else value)
    return results


def _set_attr(venv: ArenaBatch, views: BatchViews, name: str, values: list) -> None:
    for env, value in zip(venv.envs, values, strict=True):
        setattr(env, name, value)


_HANDLERS = {"step": _step, "reset": _reset, "call": _call, "set_attr": _set_attr}


def _write_info(columns: dict, j: int, info: dict) -> None:
    for key, column in columns.items():
        column[j] = info[key]


def _send_error(conn, exc: Exception) -> None:
    text = traceback.format_exc()
    try:
        conn.send(("error", exc, text))
    except Exception:  # noqa: BLE001 - an exception that cannot be pickled: send its text
        conn.send(("error", RuntimeError(f"{type(exc).__name__}: {exc}"), text))

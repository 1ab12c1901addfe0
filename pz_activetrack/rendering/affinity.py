"""Which cores a process's threads run on (Linux; elsewhere these do nothing).

An env process steps in two threads that hand over to each other several times per
step: Python's, which moves the robots and submits the frame, and the Vulkan driver's
queue thread, which renders it (lavapipe on CPUs) and wakes Python when the picture is
there. Pinned to one core, the hand-offs are plain context switches; spread over two,
each one wakes a sleeping core first, which on virtual machines costs tens of
microseconds per hand-off (measured: docs/performance.md). Worker processes of a vector
env are therefore pinned one to a core (:mod:`pz_activetrack.vector.vector_env`), and run under
Linux's ``SCHED_BATCH`` policy (:func:`batch_scheduling`).
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Callable, Iterable

_sched_getcpu = getattr(ctypes.CDLL(None), "sched_getcpu", None)  # glibc and musl; absent on macOS


def usable_cores() -> list[int]:
    """The cores this process may run on, in order."""
    if hasattr(os, "sched_getaffinity"):
        return sorted(os.sched_getaffinity(0))
    return list(range(os.cpu_count() or 1))


def pin_process(core: int, pid: int | None = None) -> bool:
    """Pin every thread of process ``pid`` (default: this one) to ``core``. For this
    process the calling thread is pinned too, so threads it starts later (the renderer's)
    inherit the core. Returns False where that is not possible (not Linux, process gone)."""
    if not hasattr(os, "sched_setaffinity"):
        return False
    return _for_each_thread(pid, lambda tid: os.sched_setaffinity(tid, {core}))


def _for_each_thread(pid: int | None, apply: Callable[[int], None]) -> bool:
    """``apply(thread id)`` to every thread of process ``pid``; for this process (None) to the
    calling thread first (as id 0), so that the threads it starts from then on inherit the
    setting. False when the process's threads cannot be listed or the calling thread refuses."""
    try:
        if pid is None:
            apply(0)  # 0: the calling thread
            pid = os.getpid()
        threads = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return False
    for tid in threads:
        try:
            apply(int(tid))
        except OSError:
            continue  # the thread has exited meanwhile
    return True


def thread_ids() -> set[int]:
    """The ids of this process's threads (empty where /proc does not exist)."""
    try:
        return {int(tid) for tid in os.listdir("/proc/self/task")}
    except OSError:
        return set()


def current_core() -> int | None:
    """The core the calling thread runs on now, or None where that cannot be asked."""
    if _sched_getcpu is None:
        return None
    core = _sched_getcpu()
    return core if core >= 0 else None


class CoreFollower:
    """Keeps ``threads`` on the core of the thread that calls it: each call costs one
    ``sched_getcpu``, and a ``sched_setaffinity`` per thread when the caller has moved."""

    def __init__(self, threads: Iterable[int]) -> None:
        self.threads = tuple(threads)
        self._core: int | None = None

    def __call__(self) -> None:
        core = current_core()
        if core is None or core == self._core or not hasattr(os, "sched_setaffinity"):
            return
        self._core = core
        for tid in self.threads:
            try:
                os.sched_setaffinity(tid, {core})
            except OSError:
                continue  # the thread has exited

    def release(self) -> None:
        """Let the threads run anywhere this process may run again."""
        self._core = None
        if hasattr(os, "sched_setaffinity"):
            for tid in self.threads:
                try:
                    os.sched_setaffinity(tid, set(usable_cores()))
                except OSError:
                    continue


def batch_scheduling(pid: int | None = None, batch: bool = True) -> bool:
    """Put every thread of process ``pid`` (default: this one, the calling thread first, so
    that the threads it starts from now on inherit it) under Linux's ``SCHED_BATCH`` policy,
    or back under the default ``SCHED_OTHER`` with ``batch=False``. A ``SCHED_BATCH`` thread
    that wakes up does not preempt the thread running on its core. A vector env's parent
    writes each worker its actions in turn; under the default policy a worker pinned to the
    parent's core takes the core as soon as its pipe is written, and the parent's write to
    the next worker waits for it (sending the actions: 0.6 ms a step against 0.2 on 2
    cores, measured 2026-12-14, docs/performance.md).
    Returns False where the policy does not exist (not Linux) or cannot be set."""
    policy = getattr(os, "SCHED_BATCH" if batch else "SCHED_OTHER", None)
    if policy is None or not hasattr(os, "sched_setscheduler"):
        return False
    return _for_each_thread(pid, lambda tid: os.sched_setscheduler(tid, policy, os.sched_param(0)))

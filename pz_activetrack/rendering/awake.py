"""Keep this process's cores from going idle while its envs step (opt-in): halt polling in user space.

Why: a step hands work from one thread or process to another several times (Python ->
lavapipe's queue thread, which renders the frame -> Python; in a vector env, parent ->
workers -> parent). When the receiver's core has nothing else to run, the kernel halts
it, and waking a halted core is slow on virtual machines whose kernel does not poll
before halting (guest halt polling off: :func:`guest_halt_poll_ns` is 0, as on the
2-core machines of docs/performance.md): the host has to schedule that virtual CPU
again. Setting ``guest_halt_poll_ns`` needs root; this module does the same from user
space.

What: with ``PZ_ACTIVETRACK_KEEP_CORES_AWAKE=1``, the process that creates the renderer
(:func:`pz_activetrack.rendering.renderer.get_renderer`) starts one small helper process per core
it may use (a vector env's worker: its own core; ``VectorEnvOptions.keep_cores_awake``). A helper runs under Linux's
``SCHED_IDLE`` policy, so it gets a core only when nothing else wants it and gives it up
at once to any thread that wakes there; it spins while an env of this process has
submitted a frame within the last :data:`IDLE_AFTER_S` (:func:`touch`, once a step) and
sleeps otherwise, so that an env left alone costs no CPU. Helpers exit with the process
that started them. Episodes do not change: the helpers share nothing with the
simulation. Off by default: measured on the 2-core machines, the helpers gained 0.95-1.17x
for one env process and 0.99-1.12x for a vector env, less and less reliably than the
kernel's own polling (docs/performance.md).
"""

from __future__ import annotations

import atexit
import mmap
import os
import struct
import subprocess
import sys
import time
from collections.abc import Iterable
from pathlib import Path

KEEP_AWAKE_ENV = "PZ_ACTIVETRACK_KEEP_CORES_AWAKE"
KEEP_AWAKE_VALUES = ("0", "1")
HALT_POLL_PATH = Path("/sys/module/haltpoll/parameters/guest_halt_poll_ns")
IDLE_AFTER_S = 0.05
"""a helper spins while a frame was submitted within this many seconds, and sleeps after"""
SPIN_CHUNK_S = 0.002
"""a helper re-reads the last submission time (and checks its parent) this often while spinning"""
START_TIMEOUT_S = 10.0  # a helper is a bare Python interpreter: it starts in tens of milliseconds
HELPER_NAME = b"pz-awake"  # the helpers' name in ps / top (prctl PR_SET_NAME)

# The helper's program: no package import, so that it starts in milliseconds.
# argv: shared-memory fd, core, parent pid, IDLE_AFTER_S, SPIN_CHUNK_S, name
_HELPER = r"""
import ctypes, mmap, os, struct, sys, time
fd, core, parent = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
idle_after, chunk = float(sys.argv[4]), float(sys.argv[5])
try:
    ctypes.CDLL(None).prctl(15, sys.argv[6].encode(), 0, 0, 0)  # PR_SET_NAME
except (OSError, AttributeError):
    pass
os.sched_setaffinity(0, {core})
os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
shared = mmap.mmap(fd, 8, prot=mmap.PROT_READ)
clock = time.monotonic
while os.getppid() == parent:
    (last,) = struct.unpack_from("d", shared)
    now = clock()
    if now - last < idle_after:
        end = now + chunk
        while clock() < end:
            pass
    else:
        time.sleep(idle_after / 2)
"""


class CoreWaker:
    """The helpers of one process (module docstring): one per core in ``cores``."""

    def __init__(self, cores: Iterable[int]) -> None:
        self.cores = tuple(sorted(set(cores)))
        if not self.cores:
            raise ValueError("CoreWaker needs at least one core")
        if not hasattr(os, "memfd_create") or not hasattr(os, "SCHED_IDLE"):
            raise OSError("keeping cores awake needs Linux (memfd_create and SCHED_IDLE)")
        fd = os.memfd_create("pz_activetrack_awake")
        try:
            os.ftruncate(fd, 8)
            self._shared = mmap.mmap(fd, 8)
            self._helpers = [
                subprocess.Popen(
                    [sys.executable, "-S", "-c", _HELPER, str(fd), str(core), str(os.getpid()),
                     repr(IDLE_AFTER_S), repr(SPIN_CHUNK_S), HELPER_NAME.decode()],
                    pass_fds=(fd,), stdin=subprocess.DEVNULL, close_fds=True,
                )
                for core in self.cores
            ]
        finally:
            os.close(fd)  # the mapping and the helpers keep the memory alive
        self._wait_until_running()

    def _wait_until_running(self) -> None:
        """Return once every helper runs under SCHED_IDLE (its program's first steps)."""
        deadline = time.monotonic() + START_TIMEOUT_S
        for helper in self._helpers:
            while True:
                if helper.poll() is not None:
                    self.stop()
                    raise OSError(f"a {HELPER_NAME.decode()} helper exited at start (code {helper.returncode})")
                try:
                    if os.sched_getscheduler(helper.pid) == os.SCHED_IDLE:
                        break
                except OSError:
                    pass  # not there yet
                if time.monotonic() > deadline:
                    self.stop()
                    raise OSError(f"the {HELPER_NAME.decode()} helpers did not start within {START_TIMEOUT_S} s")
                time.sleep(0.002)

    @property
    def pids(self) -> list[int]:
        return [helper.pid for helper in self._helpers]

    def touch(self) -> None:
        """An env of this process is stepping: keep spinning for the next IDLE_AFTER_S."""
        struct.pack_into("d", self._shared, 0, time.monotonic())

    def stop(self) -> None:
        """End the helpers (idempotent)."""
        for helper in self._helpers:
            if helper.poll() is None:
                helper.kill()
        for helper in self._helpers:
            helper.wait()


_waker: CoreWaker | None = None


def requested() -> bool:
    """Whether ``PZ_ACTIVETRACK_KEEP_CORES_AWAKE`` asks for helpers ("1"; "0" or unset: no).
    A vector env passes its ``VectorEnvOptions.keep_cores_awake`` to its workers this way."""
    value = os.environ.get(KEEP_AWAKE_ENV, "0")
    if value not in KEEP_AWAKE_VALUES:
        raise ValueError(f"{KEEP_AWAKE_ENV}={value!r}: use 1 (keep the cores awake while envs step) or 0")
    return value == "1"


def start(cores: Iterable[int]) -> CoreWaker:
    """Start this process's helpers on ``cores`` (once: a second call returns the first's)."""
    global _waker
    if _waker is None:
        _waker = CoreWaker(cores)
    return _waker


def touch() -> None:
    """Called once a step, before a frame is submitted; nothing without helpers."""
    if _waker is not None:
        _waker.touch()


@atexit.register
def stop() -> None:
    """End this process's helpers, if any (also run at exit)."""
    global _waker
    if _waker is not None:
        _waker.stop()
        _waker = None


def guest_halt_poll_ns() -> int | None:
    """How long (ns) an idle virtual CPU polls before the kernel halts it (Linux's
    ``cpuidle-haltpoll`` driver in a KVM guest), or None where that driver is absent
    (bare metal, other systems). 0: every idle core halts at once, which makes waking it
    slow (module docstring)."""
    try:
        return int(HALT_POLL_PATH.read_text().strip())
    except (OSError, ValueError):
        return None

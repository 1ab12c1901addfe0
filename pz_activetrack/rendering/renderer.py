"""The process-wide SAPIEN renderer.

SAPIEN compiles its shaders when the first renderer is made (3.5-7 s on lavapipe), and
again whenever the last scene using a renderer has died. One renderer is therefore kept
alive for the whole process and shared by every scene (:func:`get_renderer`).

Device: SAPIEN picks the best Vulkan device by itself (an NVIDIA GPU through the NVIDIA
Vulkan driver when there is one, else e.g. Mesa's lavapipe on the CPU), so the same code
runs on both. ``PZ_ACTIVETRACK_RENDER_DEVICE`` names another one, in SAPIEN's aliases:
``cuda:0``, ``cpu`` (a software device), ``pci:0000:01:00.0``.

Lavapipe threads: Mesa's CPU Vulkan driver splits each frame over ``LP_NUM_THREADS``
rasteriser threads (default: one per core). For 64 x 64 frames the hand-off costs more
than it saves, and the threads compete with the other processes of a vector env, so
unless ``LP_NUM_THREADS`` is already set, this module sets it to 0 (render in the
calling thread) before SAPIEN opens a Vulkan device (:func:`single_threaded_lavapipe`).
Importing SAPIEN opens no device, so the import itself may come first.
It affects only lavapipe. Measured with ``python -m benchmarks.bench``: see
docs/performance.md.
"""

from __future__ import annotations

import contextlib
import io
import os
import warnings

import sapien

from ..exceptions import NoRenderingDeviceError
from . import awake
from .affinity import CoreFollower, current_core, pin_process, thread_ids, usable_cores

_renderer = None
_follower: CoreFollower | None = None  # the renderer's threads, kept on the stepping thread's core
RENDER_DEVICE_ENV = "PZ_ACTIVETRACK_RENDER_DEVICE"
LAVAPIPE_THREADS_ENV = "LP_NUM_THREADS"
RENDER_AFFINITY_ENV = "PZ_ACTIVETRACK_RENDER_AFFINITY"
RENDER_AFFINITIES = ("follow", "free", "pin")
COLOR_PICTURE = "Color"  # SAPIEN's name of a camera's colour picture


def single_threaded_lavapipe() -> None:
    """Let lavapipe render in the calling thread unless ``LP_NUM_THREADS`` is set (see
    the module docstring). Mesa reads it when the Vulkan device is opened."""
    os.environ.setdefault(LAVAPIPE_THREADS_ENV, "0")


def get_renderer():
    """Return the shared :class:`sapien.render.SapienRenderer`, creating it once.

    Raises :class:`NoRenderingDeviceError` (naming the setup command) when SAPIEN
    cannot find a Vulkan device, instead of SAPIEN's bare ``RuntimeError``.
    """
    global _renderer
    if _renderer is None:
        single_threaded_lavapipe()
        with warnings.catch_warnings():
            # "Failed to find system libvulkan. Fallback to SAPIEN builtin libvulkan."
            warnings.simplefilter("ignore", UserWarning)
            alias = os.environ.get(RENDER_DEVICE_ENV)
            try:
                device = sapien.Device(alias) if alias else None
            except RuntimeError as exc:
                raise NoRenderingDeviceError(
                    f"{RENDER_DEVICE_ENV}={alias!r}: {exc}; unset it to let SAPIEN choose, or name a device "
                    "listed by python -m pz_activetrack.tools.device_check") from exc
            before = thread_ids()
            try:
                _renderer = sapien.render.SapienRenderer(device=device)
            except RuntimeError as exc:
                raise NoRenderingDeviceError(str(exc)) from exc
            _start_following(thread_ids() - before)
            if awake.requested():  # after any pinning: the helpers go to the cores left to this process
                awake.start(usable_cores())
        # Read colour back as 8-bit RGBA: 4x fewer bytes than float32 and no conversion.
        # This is a process-wide SAPIEN setting.
        sapien.render.set_picture_format(COLOR_PICTURE, "r8g8b8a8unorm")
    return _renderer


def _start_following(threads: set[int]) -> None:
    global _follower
    mode = os.environ.get(RENDER_AFFINITY_ENV, "free")
    if mode not in RENDER_AFFINITIES:
        raise ValueError(f"{RENDER_AFFINITY_ENV}={mode!r}: choose one of {RENDER_AFFINITIES}")
    if mode == "follow" and threads and "llvmpipe" in device_summary():
        _follower = CoreFollower(threads)
    elif mode == "pin":
        pin_to_one_core()


def pin_to_one_core() -> int | None:
    """``PZ_ACTIVETRACK_RENDER_AFFINITY=pin``: every thread of this process, the calling one
    included, kept on the core the calling thread runs on (the first usable core where that
    cannot be asked). The Python thread and the renderer's queue thread then hand over on one
    core: no hand-off waits for a sleeping core to wake, which on a 2-core virtual machine
    made one env process 1.2-1.7x faster (docs/performance.md). Threads started later
    inherit the core, torch's included, so this is for processes that step envs (samplers,
    evaluation workers, one process of N independent ones pinned by its launcher), not for
    one that also trains on several cores. Returns the core, or None where threads cannot
    be pinned."""
    cores = usable_cores()
    core = current_core()
    if core not in cores:
        core = cores[0]
    return core if pin_process(core) else None


def follow_render_threads() -> None:
    """Before a frame is submitted: move the renderer's threads to the calling thread's
    core if it has moved (lavapipe only, and only with ``PZ_ACTIVETRACK_RENDER_AFFINITY=follow``).
    Python and lavapipe's queue thread hand over to each other several times per frame;
    on one core each hand-off is a context switch, on two it first wakes a sleeping core
    (docs/performance.md). The stepping thread itself stays free to move. Off by default:
    measured on 2 cores, one env process ran at 563 env steps/s following against 667
    free (docs/performance.md), so it is kept as an option to measure on other machines."""
    if _follower is not None:
        _follower()


def renderer_exists() -> bool:
    """True once this process has created SAPIEN's renderer (a forked child would hang in Vulkan)."""
    return _renderer is not None


def set_camera_shader(shader: str) -> None:
    """Select the shader for cameras created from now on ("minimal" or "default")."""
    sapien.render.set_camera_shader_dir(shader)


def device_summary() -> str:
    """SAPIEN's one-line-per-device summary of the Vulkan devices it sees."""
    single_threaded_lavapipe()
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        summary = sapien.render.get_device_summary()
    return (summary or buffer.getvalue()).strip()


def device_name() -> str:
    """The first Vulkan device SAPIEN lists, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)"."""
    lines = device_summary().splitlines()
    return lines[0].removeprefix("GPU: ") if lines else "unknown device"


def display_available() -> bool:
    """True when a window can be opened (an X11 or Wayland display is set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))

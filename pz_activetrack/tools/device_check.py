"""Check that SAPIEN can render here: ``python -m pz_activetrack.tools.device_check``.

Exit status 0 when SAPIEN opens a Vulkan device (and, with ``--render``, renders a
64x64 camera frame on it; the first frame compiles the shaders, seconds on lavapipe); 2
otherwise, with one line saying why and what to install (the error contract of
:mod:`pz_activetrack.tools.cli`: ``--debug`` adds the traceback, an unexpected error keeps its
traceback and exits 1). ``--quiet`` prints nothing; ``--describe`` prints the device in
one line. The check runs in this process, so call it as a subprocess if a crash of the
Vulkan driver must not take the caller down (the setup script does).
"""

from __future__ import annotations

import sys

import numpy as np

from ..exceptions import NoRenderingDeviceError
from .cli import USAGE_STATUS, ArgumentParser, run_main

PROG = "python -m pz_activetrack.tools.device_check"


def check(render: bool = False) -> str:
    """Open the renderer (and render one frame); return a one-line description or raise."""
    # Imported here, not at the top: this is the probe the setup script runs before
    # anything else, and a SAPIEN that cannot load its Vulkan library must come out as a
    # failed check with its reason, not as an import error of this module.
    try:
        import sapien

        from ..rendering.renderer import COLOR_PICTURE, device_name, get_renderer, set_camera_shader
    except (ImportError, OSError) as exc:
        raise NoRenderingDeviceError(f"SAPIEN cannot be loaded: {exc}") from exc

    get_renderer()
    description = f"SAPIEN {sapien.__version__} renders on {device_name()}"
    if not render:
        return description
    scene = sapien.Scene()
    scene.set_ambient_light([0.5, 0.5, 0.5])
    builder = scene.create_actor_builder()
    builder.add_box_visual(half_size=[0.1, 0.1, 0.1], material=[1.0, 0.0, 0.0, 1.0])
    builder.build_static(name="probe")
    set_camera_shader("minimal")  # SAPIEN's own, whatever an earlier scene of this process chose
    camera = scene.add_camera("probe", 64, 64, 1.0, 0.01, 10.0)
    camera.entity.set_pose(sapien.Pose([-1.0, 0.0, 0.0]))
    scene.update_render()
    camera.take_picture()
    rgb = camera.get_picture(COLOR_PICTURE)
    if rgb.shape[:2] != (64, 64) or not np.isfinite(rgb).all() or rgb[..., 0].max() <= 0:
        raise NoRenderingDeviceError("the Vulkan device rendered an empty or invalid frame")
    return description


def main(argv: list[str] | None = None) -> int:
    # argparse, not tyro: this probe runs before anything else is known to work
    parser = ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument("--quiet", action="store_true", help="print nothing, only set the exit code")
    parser.add_argument("--describe", action="store_true", help="print the device in one line")
    parser.add_argument("--render", action="store_true", help="also render a test frame")

    def body(args: list[str]) -> int:
        options = parser.parse_args(args)
        try:
            description = check(render=options.render)
        except NoRenderingDeviceError:
            if options.quiet:
                return USAGE_STATUS
            raise
        if not options.quiet:
            print(description if options.describe else f"OK: {description}")
        return 0

    return run_main(PROG, body, argv)


if __name__ == "__main__":
    sys.exit(main())

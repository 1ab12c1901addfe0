"""Shared fixtures. Tests use the real SAPIEN simulator and renderer, except those marked
``fast`` (``make test-fast``: pure functions and configuration), which are kept from
opening SAPIEN's renderer."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from pz_activetrack.rendering import renderer

ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = Path(os.environ.get("PZ_TEST_ARTIFACTS", ROOT / "artifacts" / "tests"))


@pytest.fixture(autouse=True)
def _fast_tests_stay_off_the_simulator(request, monkeypatch):
    """A test marked ``fast`` fails if it opens the renderer (i.e. builds a SAPIEN scene)."""
    if request.node.get_closest_marker("fast") is not None:
        def refuse():
            raise AssertionError("a test marked fast opened SAPIEN's renderer; drop the fast mark")

        monkeypatch.setattr(renderer, "get_renderer", refuse)
        monkeypatch.setattr("pz_activetrack.sim.scene.get_renderer", refuse)


@pytest.fixture
def closing():
    """``closing(env)`` returns ``env`` and closes it after the test, passed or failed;
    for anything with a ``close()`` (envs, worlds, vector envs)."""
    made = []

    def register(thing):
        made.append(thing)
        return thing

    yield register
    for thing in reversed(made):
        thing.close()


@pytest.fixture(scope="session")
def artifacts() -> Path:
    """Folder for files a person looks at after the run (frames, videos)."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    return ARTIFACTS


@pytest.fixture(scope="session")
def display():
    """A display for render_mode='human' in child processes: the existing one, or a
    private Xvfb (this process never connects to it: an X client whose server goes away
    exits with status 1)."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.fail("render_mode='human' tests need a display or Xvfb: run `bash scripts/setup.sh` "
                    "with PZ_TEST_TOOLS=1 (make test does), or apt-get install xvfb")
    # Xvfb picks a free display itself and writes its number to the pipe (-displayfd),
    # so parallel test runs never collide; a loaded machine may take a while to start it.
    # -noreset: by default Xvfb resets when its last client leaves, and a child that
    # connects during that reset fails ("Failed to open display").
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(write_fd), "-screen", "0", "1024x768x24", "-nolisten", "tcp",
                             "-noreset"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, pass_fds=(write_fd,))
    os.close(write_fd)
    with os.fdopen(read_fd) as pipe:
        line = pipe.readline().strip()  # blocks until Xvfb is ready (or has died)
    if not line:
        proc.kill()
        pytest.fail("Xvfb did not start")
    number = f":{line}"
    try:
        yield number
    finally:
        proc.terminate()
        proc.wait(timeout=10)

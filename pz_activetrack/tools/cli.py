"""Command-line front ends: arguments from typed dataclasses, plain errors, quiet logs.

Every command of the project parses its arguments with :func:`parse`, which builds the
command line from a dataclass with ``tyro`` (each field a flag, its docstring the help,
``Literal`` choices from the registries that define them), and runs its work inside
:func:`run_main`, which turns errors into exit statuses:

* a user error (a bad argument or config value, a missing or unreadable checkpoint, an
  unknown setup, target or module, no Vulkan device, an output folder that cannot be
  written) prints one line ``prog: error: ...`` on stderr and exits with status 2;
* ``--debug`` anywhere on the command line shows the traceback of such errors too;
* anything else is a bug: the traceback is kept and the status is 1.

Commands check what they can before they start working (:func:`check_writable` for
output folders, the specs of trackers and targets), so that a bad argument creates
nothing; a folder a command creates and then abandons before its work began (e.g. no
Vulkan device at the first reset) is removed again (:func:`removed_if_unused`).

Output. A command's dataclass derives from :class:`OutputOptions`:

* progress bars (every one goes through :func:`progress_bar`) are shown when stderr is
  a terminal; ``--progress`` shows them in a log too, at most one line every
  :data:`LOG_INTERVAL_S` seconds; ``--no-progress`` hides them;
* ``--quiet`` hides the bars and the informational lines (:func:`info`: what was done,
  where it was written); results are still written, and errors still reported.

:func:`parse` records these choices in the environment variables :data:`PROGRESS_ENV`
(``auto``, ``on`` or ``off``) and :data:`QUIET_ENV` (``1``), so that worker processes
(``multiprocessing`` spawn, SuperSuit's workers, the benchmark's child processes)
inherit them; set them by hand to silence a command that is not run from a terminal.
:func:`run_main` restores them afterwards, so in-process calls do not leak settings.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import shutil
import sys
import tempfile
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import tyro
from tqdm import tqdm

from ..exceptions import ActiveTrackError, ConfigError, OutputError

T = TypeVar("T")
DEBUG_FLAG = "--debug"
USAGE_STATUS = 2
# Errors a user can fix: the package's own (config values, checkpoints, runs, the
# rendering device, output folders) and an output location the user may not write to.
USER_ERRORS: tuple[type[BaseException], ...] = (ActiveTrackError, PermissionError, IsADirectoryError,
                                                NotADirectoryError)
PROGRESS_ENV = "PZ_ACTIVETRACK_PROGRESS"
QUIET_ENV = "PZ_ACTIVETRACK_QUIET"
PROGRESS_MODES = ("auto", "on", "off")
LOG_INTERVAL_S = 10.0  # a progress bar written to a log (not a terminal) updates at most this often
SCRIPT_PREFIX = "pz-activetrack-"  # console scripts name themselves in messages
_BOX = re.compile(r"[\u2500-\u257f]+")  # box-drawing characters of tyro's error panels


@dataclass(frozen=True)
class OutputOptions:
    """How much a command says while it works (the base of every command's dataclass)."""

    progress: tyro.conf.FlagCreatePairsOff[bool] = False
    """show progress bars even when stderr is not a terminal (in a log: a line every 10 s at most)"""
    no_progress: tyro.conf.FlagCreatePairsOff[bool] = False
    """no progress bars, not even on a terminal"""
    quiet: tyro.conf.FlagCreatePairsOff[bool] = False
    """no progress bars and no informational lines (results are still written, errors reported)"""

    def __post_init__(self) -> None:
        if self.progress and self.no_progress:
            raise ConfigError("--progress and --no-progress exclude each other")

    def progress_mode(self) -> str:
        if self.quiet or self.no_progress:
            return "off"
        return "on" if self.progress else "auto"

    def apply(self) -> None:
        """Make these settings this process's and its workers' (see the module docstring)."""
        os.environ[PROGRESS_ENV] = self.progress_mode()
        os.environ[QUIET_ENV] = "1" if self.quiet else "0"


def progress_mode() -> str:
    """``auto`` (bars on a terminal), ``on`` or ``off``, from :data:`PROGRESS_ENV` and :data:`QUIET_ENV`."""
    if is_quiet():
        return "off"
    mode = os.environ.get(PROGRESS_ENV, "auto")
    return mode if mode in PROGRESS_MODES else "auto"


def is_quiet() -> bool:
    return os.environ.get(QUIET_ENV) == "1"


def progress_bar(iterable: Iterable | None = None, *, enabled: bool = True, **kwargs: Any) -> tqdm:
    """A tqdm bar on stderr that follows the command's output settings: shown on a terminal,
    in a log only with ``--progress`` and then at most one line every :data:`LOG_INTERVAL_S`
    seconds (in ASCII), never with ``--no-progress``, ``--quiet`` or ``enabled=False``."""
    terminal = sys.stderr.isatty()
    mode = progress_mode()
    show = enabled and mode != "off" and (terminal or mode == "on")
    if not terminal:
        kwargs.setdefault("mininterval", LOG_INTERVAL_S)
        kwargs.setdefault("ascii", True)
    return tqdm(iterable, disable=not show, file=sys.stderr, **kwargs)


def info(*parts: Any) -> None:
    """An informational line on stdout (what was done, where it went), silenced by ``--quiet``."""
    if not is_quiet():
        print(*parts, flush=True)


def display_name(prog: str) -> str:
    """The name a command goes by in its messages: the console script's when run as one
    (``pz-activetrack-eval``), else ``prog`` (``python -m eval``)."""
    script = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else ""
    return script if script.startswith(SCRIPT_PREFIX) else prog


def strip_debug(argv: Sequence[str] | None) -> tuple[list[str], bool]:
    """``argv`` (default ``sys.argv[1:]``) without ``--debug``, and whether it was there."""
    args = list(sys.argv[1:] if argv is None else argv)
    return [a for a in args if a != DEBUG_FLAG], DEBUG_FLAG in args


def parse(cls: type[T], argv: Sequence[str] | None, prog: str, description: str | None = None) -> T:
    """Build ``cls`` from the command line; a usage error prints one line and exits 2. A
    parsed :class:`OutputOptions` is applied (:meth:`OutputOptions.apply`)."""
    prog = display_name(prog)
    captured = io.StringIO()
    try:
        with contextlib.redirect_stderr(captured):
            command = tyro.cli(cls, args=list(argv or []), prog=prog, description=description)
    except SystemExit as exc:
        if exc.code not in (None, 0):
            print(f"{prog}: error: {one_line(captured.getvalue())} (see {prog} --help)", file=sys.stderr)
        else:
            sys.stderr.write(captured.getvalue())
        raise
    except USER_ERRORS as exc:  # a config value rejected while the dataclass is built
        fail(prog, exc)
    if isinstance(command, OutputOptions):
        command.apply()
    return command


def one_line(panel: str) -> str:
    """The message of a tyro error panel as one line: its first paragraph (the panel's
    frame may be drawn with box-drawing or ASCII characters)."""
    lines = panel.splitlines()
    body: list[str] = []
    for line in lines[1:]:  # lines[0] is the panel's top border with its title
        text = _BOX.sub(" ", line).strip().strip("|").strip()
        if not text or set(text) <= set("-=+_ "):  # a blank line or a rule ends the paragraph
            if body:
                break
            continue
        if text.startswith(("For full helptext", "Argument helptext", "Got errors")):
            break
        body.append(text)
    text = " ".join(body) or " ".join(_BOX.sub(" ", line).strip() for line in lines)
    return re.sub(r"\s+", " ", text).strip() or "invalid arguments"


def fail(prog: str, exc: BaseException, status: int = USAGE_STATUS) -> None:
    """Print ``exc`` as one line on stderr and exit with ``status``."""
    message = " ".join(str(exc).split()) or type(exc).__name__
    print(f"{display_name(prog)}: error: {message}", file=sys.stderr)
    raise SystemExit(status)


def run_main(prog: str, body: Callable[[list[str]], int | None], argv: Sequence[str] | None = None) -> int:
    """Run ``body(args)`` with the exit statuses of the module docstring."""
    args, debug = strip_debug(argv)
    try:
        with _kept_output_settings():
            return int(body(args) or 0)
    except USER_ERRORS as exc:
        if debug:
            traceback.print_exc()
        fail(prog, exc)
    except KeyboardInterrupt:
        print(f"{display_name(prog)}: interrupted", file=sys.stderr)
        return 130
    return 0


@contextlib.contextmanager
def _kept_output_settings() -> Iterator[None]:
    saved = {name: os.environ.get(name) for name in (PROGRESS_ENV, QUIET_ENV)}
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


class ArgumentParser(argparse.ArgumentParser):
    """``argparse`` with the error contract of :func:`parse`: one line, exit status 2."""

    def error(self, message: str):  # type: ignore[override]
        prog = display_name(self.prog)
        print(f"{prog}: error: {message} (see {prog} --help)", file=sys.stderr)
        raise SystemExit(USAGE_STATUS)


def check_writable(folder: str | Path, flag: str = "--out") -> Path:
    """Raise :class:`OutputError` unless ``folder`` is, or can be created as, a writable
    folder; creates nothing, so a command checks this before it works and fails at once."""
    folder = Path(folder)
    existing = folder
    while not existing.exists() and existing.parent != existing:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"cannot write to {folder}: {existing} is not a folder; choose another {flag}")
    if folder.exists() and not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write to {folder}: it is not writable; choose another {flag}")
    try:  # os.access says yes to root even where the file system says no (read-only mounts, /proc)
        Path(tempfile.mkdtemp(dir=existing, prefix=".pz-activetrack-probe-")).rmdir()
    except OSError as exc:
        raise OutputError(f"cannot write to {folder}: cannot create files in {existing} ({exc.strerror}); "
                          f"choose another {flag}") from None
    return folder


def check_writable_file(path: str | Path, flag: str = "--out") -> Path:
    """:func:`check_writable` for a file to be written: its folder, and no folder in its place."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"cannot write {path}: it is a folder; name a file with {flag}")
    check_writable(path.parent, flag)
    return path


@contextlib.contextmanager
def removed_if_unused(folder: str | Path, used: Callable[[], bool] = lambda: False) -> Iterator[Path]:
    """For a folder the block may create: if the block fails before ``used()`` is true (e.g.
    no Vulkan device at the first reset, a corrupt checkpoint), the folder is removed
    again with the parents the block created for it, so a command that failed at its start
    leaves no folder behind. A folder that existed before is never removed."""
    folder = Path(folder)
    topmost = None  # the outermost of the folder and its parents that do not exist yet
    probe = folder
    while not probe.exists() and probe.parent != probe:
        topmost, probe = probe, probe.parent
    try:
        yield folder
    except BaseException:
        if topmost is not None and topmost.is_dir() and not used():
            shutil.rmtree(topmost, ignore_errors=True)
        raise

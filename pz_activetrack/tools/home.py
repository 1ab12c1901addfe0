"""Where the shipped trackers and targets are: the *home*, a folder holding ``trackers/``
and ``targets/``.

* ``PZ_ACTIVETRACK_HOME``, when set (e.g. a checkout, or a folder with trackers of your
  own);
* else the source checkout this code runs from (the folder with ``pyproject.toml``);
* else the copy installed with the package (``pz_activetrack/shipped/``): the wheel holds
  every shipped tracker's and target's ``model.zip``, ``config.json`` and ``eval.json``,
  which is what ``eval demo``, ``eval tables`` and ``--tracker NAME`` need; their
  training logs and plots stay in the repository.

A bare name on the command line (``--tracker setup1_discrete_td``, ``--target
adversary_discrete_negative``) that is not a file or folder here names a shipped one
(:func:`resolve_tracker`, :func:`resolve_target`). Run folders and results are not in the
home: commands write them relative to the current directory. Commands that add to the
home (``experiments.ship``, ``experiments.adversary --ship``) need a home that is a
checkout or ``PZ_ACTIVETRACK_HOME`` (:func:`writable_home`), not the installed copy.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..exceptions import ConfigError, RunNotFoundError
from ..policies.export_files import TORCH_EXPORT_FILE

HOME_ENV = "PZ_ACTIVETRACK_HOME"
PACKAGE_DIR = Path(__file__).resolve().parents[1]  # pz_activetrack/ (this module is in pz_activetrack/tools/)
SOURCE_ROOT = PACKAGE_DIR.parent
INSTALLED_HOME = PACKAGE_DIR / "shipped"


def checkout() -> Path | None:
    """The source checkout this code runs from, or None for an installed package."""
    return SOURCE_ROOT if (SOURCE_ROOT / "pyproject.toml").is_file() else None


def git_checkout() -> Path | None:
    """The checkout, when it is a git repository (its commit identifies the code)."""
    root = checkout()
    return root if root is not None and (root / ".git").exists() else None


def home() -> Path:
    """The home (see the module docstring)."""
    configured = os.environ.get(HOME_ENV)
    if configured:
        path = Path(configured).expanduser()
        if not path.is_dir():
            raise ConfigError(f"{HOME_ENV}={configured!r} is not a folder; point it at a folder with trackers/ "
                              "and targets/ (e.g. a checkout of pz-activetrack) or unset it")
        return path
    return checkout() or INSTALLED_HOME


def trackers_dir() -> Path:
    return home() / "trackers"


def targets_dir() -> Path:
    return home() / "targets"


def writable_home() -> Path:
    """The home, for commands that add to it: not the copy installed with the package."""
    path = home()
    if path == INSTALLED_HOME:
        raise ConfigError(f"this command adds to the shipped trackers and targets: set {HOME_ENV} to the folder "
                          "that should hold them (e.g. a checkout of pz-activetrack)")
    return path


def shipped(folder: Path) -> list[str]:
    """Names of the shipped models in ``folder`` (sub-folders with an SB3 ``model.zip`` or a
    torch export's ``policy.pt``)."""
    if not folder.is_dir():
        return []
    models = [p for pattern in ("*/model.zip", f"*/{TORCH_EXPORT_FILE}") for p in folder.glob(pattern)]
    return sorted({p.parent.name for p in models})


def _resolve(spec: str, folder: Path) -> str:
    if Path(spec).exists() or os.sep in spec or ":" in spec:
        return spec
    named = folder / spec
    # a learned policy (model.zip) or a parametrised one (config.json naming its policy)
    return str(named) if (named / "model.zip").is_file() or (named / "config.json").is_file() else spec


def resolve_tracker(spec: str) -> str:
    """``spec``, or the shipped tracker it names when it is a bare name that is not a path here."""
    return _resolve(spec, trackers_dir())


def resolve_target(spec: str | None) -> str | None:
    """Like :func:`resolve_tracker` for target specs (each part of a ``mix:A,B``)."""
    if spec is None:
        return None
    if spec.startswith("mix:"):
        return "mix:" + ",".join(_resolve(part.strip(), targets_dir()) for part in spec[len("mix:"):].split(","))
    return _resolve(spec, targets_dir())


def portable(path: str | None) -> str | None:
    """An absolute ``path`` inside the home as a path relative to it (``trackers/NAME``), anything
    else unchanged: what results record of a shipped tracker or target, so that they read, and
    resume, the same in every checkout."""
    if path is None or not Path(path).is_absolute():
        return path
    try:
        return Path(path).resolve().relative_to(home().resolve()).as_posix()
    except ValueError:
        return path


def require_shipped(folder: Path, names: list[str]) -> None:
    """Raise :class:`RunNotFoundError` unless every name has a ``model.zip`` in ``folder``."""
    missing = [n for n in dict.fromkeys(names) if not (folder / n / "model.zip").is_file()]
    if missing:
        have = shipped(folder)
        raise RunNotFoundError(f"{folder} lacks the shipped trackers {missing}" + (
            f" (it has {have})" if have else "") + f"; pass the folder that holds them, or set {HOME_ENV}")

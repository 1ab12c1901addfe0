"""Run folders: what ``python -m train`` writes and how the other commands find it.

A run folder (or a shipped tracker under ``trackers/``) holds ``model.zip`` and the
``config.json`` written beside it (the train config, the env config, package versions
and the git commit). Training writes them (:mod:`train.run`); evaluation, shipping and
the adversarial rounds read them through the helpers here, so that every command finds
a model and its configuration the same way.
"""

from __future__ import annotations

import json
import platform
import subprocess
import zipfile
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from ..exceptions import CheckpointError, ConfigError, RunNotFoundError
from ..policies.export_files import TORCH_EXPORT_FILE, is_torch_export
from .atomic import atomic_output
from .home import git_checkout

VERSIONED_PACKAGES = ("pz-activetrack", "sapien", "pettingzoo", "gymnasium", "supersuit", "stable-baselines3",
                      "torch", "numpy")


def package_versions() -> dict[str, str]:
    """Python and the versions of the packages a result depends on."""
    versions = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = "missing"
    return versions


def git_commit() -> str:
    """The source tree's commit, ``+dirty`` when it has uncommitted changes, or "unknown";
    for code that is not a git checkout (an installed package), ``pz-activetrack==VERSION``
    (asking git there could name the commit of whatever repository encloses it)."""
    root = git_checkout()
    if root is None:
        return f"pz-activetrack=={package_versions()['pz-activetrack']}"
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain"], cwd=root, capture_output=True, text=True,
                               timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    if out.returncode != 0:
        return "unknown"
    return out.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def load_model(cls, path: str | Path, **kwargs):
    """``cls.load(path, **kwargs)`` (an SB3 algorithm), a missing or corrupt file raising
    :class:`CheckpointError`."""
    try:
        return cls.load(path, **kwargs)
    except Exception as exc:  # SB3 raises many kinds on a truncated or foreign zip
        raise CheckpointError(f"{path} is not a readable {cls.__name__} checkpoint ({type(exc).__name__}: {exc}); "
                              "retrain it or restore it") from exc


def save_model_atomic(model, path: Path) -> None:
    """``model.save`` to a temporary file in the same folder, then an atomic rename."""
    with atomic_output(path) as tmp:
        model.save(tmp)


def model_path(spec: str | Path) -> Path:
    """The model file of a run folder, shipped tracker folder or model file, checked to
    exist with its ``config.json``: an SB3 ``model.zip``, or the ``policy.pt`` of a torch
    export (:mod:`pz_activetrack.policies.torch_policy`, e.g. from ``python -m train.rllib``)."""
    path = Path(spec)
    model = path / "model.zip" if path.is_dir() else path
    if path.is_dir() and is_torch_export(path):
        model = path / TORCH_EXPORT_FILE
    if not model.is_file() or not (model.parent / "config.json").is_file():
        raise RunNotFoundError(
            f"{str(spec)!r} is not a folder or model.zip (or policy.pt) with a config.json beside it "
            "(as written by python -m train, python -m experiments.ship or python -m train.rllib)"
        )
    if not zipfile.is_zipfile(model):  # cheap: a truncated or foreign file fails before any work
        raise CheckpointError(f"{model} is not a readable checkpoint (not a complete zip file: truncated?); "
                              "retrain it or restore it")
    return model


def run_config(spec: str | Path) -> dict:
    """The whole ``config.json`` beside a run's model."""
    config_path = model_path(spec).parent / "config.json"
    try:
        data = json.loads(config_path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{config_path} is not valid JSON ({exc}); restore it from the run or trackers/") from exc
    if not isinstance(data, dict) or "train" not in data:
        raise ConfigError(f"{config_path} is not a training config (as written by python -m train): no 'train' part")
    return data


def train_config(spec: str | Path) -> dict:
    """The ``"train"`` part of a run's ``config.json``."""
    return run_config(spec)["train"]

"""LeRobot datasets of recorded episodes (:mod:`eval.record`): ``python -m eval record --format lerobot``.

The dataset is written with LeRobot's own API (``LeRobotDataset.create``, ``add_frame`` for
every step, ``save_episode`` for every episode, ``finalize``), from the standalone
``lerobot-dataset`` package (module ``ledataset``: LeRobot's dataset code, format v3.0,
without LeRobot's robots and policies). It is an optional dependency that the main venv
cannot hold (it pins numpy < 2.3 through opencv-python-headless): the writer runs in the
venv that ``scripts/compat.sh lerobot`` builds (``.venv-compat/lerobot``, docs/datasets.md).

One LeRobot frame per env step, LeRobot's layout: frame ``t`` holds the observation the
tracker acted on, its action, and under ``next.`` what the step gave back (reward,
termination, truncation). The images are stored as PNG (lossless; ``use_videos=False``).
The env's infos of the frame's observation, ground truth included, are ``info.<key>``
features: not ``observation.<key>``, which LeRobot's policies take as their inputs, so that
no policy trained on the dataset is handed the target's true pose by default. The last
observation of an episode (after its last action) has no frame. Only the tracker acts
through the recorder (the target's policy runs inside the env), so the tracker's action is
the one action feature, named after its agent (``action.tracker_0``).

``out`` is the datasets root: the dataset is the folder ``out / name``, the ``root`` that
``LeRobotDataset(name, root=...)`` loads. It is written into a hidden temporary folder
inside ``out`` and moved into place when complete (:func:`eval.record.staged`). How the
episodes were made (:meth:`eval.record.Recorder.metadata`) is ``meta/pz_activetrack.json``
beside LeRobot's ``meta/info.json``.
"""

from __future__ import annotations

import importlib.util
import json
import re
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from pz_activetrack.exceptions import ConfigError
from pz_activetrack.sim.scene import TRACKER

from .record import Episode, Recorder, RecordSpec, record_staged

DATASET_NAME = re.compile(r"[-\w]+")
INSTALL_HINT = ("build its venv with scripts/compat.sh lerobot and run "
                ".venv-compat/lerobot/bin/python -m eval record --format lerobot ...")
METADATA_FILE = Path("meta") / "pz_activetrack.json"
IMAGE_KEY = "observation.image"
ACTION_KEY = f"action.{TRACKER}"
ROBOT_TYPE = "e-puck"
# the modules the writer and the loader import (lerobot-dataset does not require torch and torchvision)
REQUIRED_MODULES = ("ledataset", "torch", "torchvision")
FEATURES = {
    IMAGE_KEY: "the tracker's camera image the action was chosen on: (64, 64, 3) uint8 (height, width, RGB) as a "
               "PNG image; a learned tracker's own image format (channels first, float, stacked frames) as an "
               "array of its dtype and shape",
    ACTION_KEY: "the tracker's action: (1,) int64 discrete index, or (2,) float32 (left, right) wheel speeds",
    "next.reward": "(1,) float64: the tracker's reward for this step's action",
    "next.terminated": "(1,) bool: the step lost the target",
    "next.truncated": "(1,) bool: the step reached max_cycles",
    "info.<key>": "the env's info of the frame's observation (tracker infos and ground truth, see ground_truth and "
                  "tracker_info); scalars as (1,)",
}


def dataset_name_of(name: str) -> str:
    """``name`` if it is a dataset name (letters, digits, ``_`` and ``-``)."""
    if not DATASET_NAME.fullmatch(name):
        raise ConfigError(f"--name {name!r} is not a dataset name: use letters, digits, '_' and '-' (no '/'), "
                          "e.g. crowd_train-privileged")
    return name


def record_lerobot(spec: RecordSpec, out: str | Path, name: str | None = None, overwrite: bool = False,
                   progress: bool = False) -> dict:
    """Record ``spec``'s episodes as the LeRobot dataset ``name`` (default
    :meth:`RecordSpec.default_name`), the folder ``out / name``; return what was written.
    An existing dataset is replaced only with ``overwrite``; a failure (a full disk, a
    tracker that cannot act in the env) leaves ``out`` as it was."""
    name = dataset_name_of(name or spec.default_name())
    result = record_staged(spec, out, name, overwrite, "lerobot", _require_lerobot,
                           lambda recorder, tmp: _write(recorder, name, tmp / name, progress))
    return {**result, "load": f"LeRobotDataset({name!r}, root={result['path']!r}) (docs/datasets.md, 'LeRobot')"}


def _require_lerobot() -> None:
    """lerobot-dataset and the torch it runs on importable, checked before any episode is played."""
    missing = [m for m in REQUIRED_MODULES if importlib.util.find_spec(m) is None]
    if missing:
        raise ConfigError(f"--format lerobot needs LeRobot's dataset library (the lerobot-dataset package; missing "
                          f"here: {', '.join(missing)}); {INSTALL_HINT}")


def lerobot_dataset_class() -> type:
    """LeRobot's ``LeRobotDataset`` (lerobot-dataset's), which writes and loads the datasets."""
    _import_torchvision()
    # optional dependency: lerobot-dataset, in .venv-compat/lerobot only (checked by _require_lerobot)
    from ledataset.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset


_torchvision_schemas: Any = None  # the torch.library fragment of _import_torchvision, kept alive


def _import_torchvision() -> None:
    """Import torchvision, also where its C++ operators cannot be loaded.

    ledataset imports torchvision when it is imported: its ``ToTensor`` turns stored images
    into tensors (torchvision's video decoding is not used for a dataset of images). PyPI's
    torchvision builds are linked to a CUDA torch; with the CPU torch of this project's
    venvs their operators do not load, and torchvision 0.28 then fails on import
    ("operator torchvision::nms does not exist"): it registers fake kernels of ``nms`` and
    ``qnms`` without checking that its operators loaded. Declaring those two operators
    first lets it import; calling them would fail, and ledataset never does."""
    global _torchvision_schemas
    if "torchvision" in sys.modules:
        return
    try:
        import torchvision  # noqa: F401
    except RuntimeError as exc:
        if "torchvision::" not in str(exc):
            raise
        for module in [m for m in sys.modules if m == "torchvision" or m.startswith("torchvision.")]:
            del sys.modules[module]
        # optional dependency, as torchvision's own import
        import torch

        _torchvision_schemas = torch.library.Library("torchvision", "FRAGMENT")
        for op in ("nms", "qnms"):
            _torchvision_schemas.define(f"{op}(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
        import torchvision  # noqa: F401, F811


def _write(recorder: Recorder, name: str, root: Path, progress: bool) -> int:
    """Record every episode into a new dataset folder ``root``; the steps written."""
    # optional dependency: lerobot-dataset (checked by _require_lerobot); datasets is one of its requirements
    import datasets

    dataset_class = lerobot_dataset_class()
    spec, dataset, steps = recorder.spec, None, 0
    bars_were_on = not datasets.are_progress_bars_disabled()
    datasets.disable_progress_bars()  # one "Map" bar per episode; the recorder shows its own
    try:
        with warnings.catch_warnings():
            # the statistics of the bool features (next.terminated, next.truncated) are computed on them as uint8
            warnings.filterwarnings("ignore", message="Converting input from bool to", category=RuntimeWarning)
            # datasets stores LeRobot's (1,) features as scalars, converting each (1,) array with float() or int()
            warnings.filterwarnings("ignore", message="Conversion of an array with ndim > 0 to a scalar",
                                    category=DeprecationWarning)
            for episode in recorder.episodes(progress):
                frames = _frames(episode)
                if dataset is None:
                    metadata = recorder.metadata()  # after a reset: the world, and so its robots, exist from then on
                    period = recorder.env.unwrapped.config.world.control_period_s
                    fps = max(1, round(1 / period))  # LeRobot's fps is an integer: 31 for the 0.032 s period
                    # video_backend: only named so that LeRobot does not look for torchcodec; nothing is a video
                    dataset = dataset_class.create(name, fps=fps, root=root,
                                                   features=_features(frames),
                                                   robot_type=ROBOT_TYPE, use_videos=False, video_backend="pyav")
                task = _task(spec)
                for t in range(len(episode)):
                    dataset.add_frame({**{key: values[t] for key, values in frames.items()}, "task": task})
                dataset.save_episode()
                steps += len(episode)
            dataset.finalize()
    finally:
        if bars_were_on:
            datasets.enable_progress_bars()
    metadata.update(format="lerobot", fps=fps, control_period_s=period, features=FEATURES)
    (root / METADATA_FILE).write_text(json.dumps(metadata, indent=2) + "\n", encoding="utf-8")
    return steps


def _frames(episode: Episode) -> dict[str, np.ndarray]:
    """The episode's features, each a (T, ...) array: frame t is observation t, action t and step t's outcome."""
    steps = len(episode)
    frames = {IMAGE_KEY: episode.observations[:steps], ACTION_KEY: _per_frame(episode.actions),
              "next.reward": _per_frame(episode.rewards), "next.terminated": _per_frame(episode.terminations),
              "next.truncated": _per_frame(episode.truncations)}
    frames.update({f"info.{key}": _per_frame(values[:steps]) for key, values in episode.infos.items()})
    return frames


def _per_frame(values: np.ndarray) -> np.ndarray:
    """(T, ...) values with scalars as (T, 1): LeRobot's shape of a number is (1,)."""
    values = np.asarray(values)
    return values.reshape(len(values), 1) if values.ndim == 1 else values


def _features(frames: dict[str, np.ndarray]) -> dict:
    """LeRobot's feature of every key of ``frames`` (dtype and shape of its first episode)."""
    features = {key: {"dtype": str(values.dtype), "shape": tuple(values.shape[1:]), "names": None}
                for key, values in frames.items()}
    image = frames[IMAGE_KEY]
    if image.dtype == np.uint8 and image.ndim == 4 and image.shape[-1] == 3:
        features[IMAGE_KEY].update(dtype="image", names=["height", "width", "channels"])
    if "info.target_bbox_px" in features:
        features["info.target_bbox_px"]["names"] = ["x", "y", "width", "height"]
    return features


def _task(spec: RecordSpec) -> str:
    """LeRobot's task of every frame (one per dataset)."""
    target = spec.target or f"{spec.setup}'s own target"
    return f"keep {target} in view at 0.2 m in {spec.setup}"

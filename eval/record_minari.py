"""Minari datasets of recorded episodes (:mod:`eval.record`): ``python -m eval record --format minari``.

The dataset is written with Minari's own API: ``minari.create_dataset_from_buffers`` with
the first episode, then ``MinariDataset.update_dataset_from_buffer`` with each later one,
so that one episode at a time is held in memory (Minari's ``DataCollector`` would append
the steps itself, but it needs JAX, the ``minari[create]`` extra). Images are stored as
raw uint8 arrays (``jpeg_encoding=False``): Minari's default JPEG would change the pixels
the tracker saw. The dataset's env spec is :class:`eval.record.RecordedTrackerEnv`'s, so
``dataset.recover_environment()`` rebuilds the env of the episodes, and the
``pz_activetrack`` part of its metadata says how they were made (:meth:`eval.record.Recorder.metadata`).

``out`` is the datasets root: ``minari.load_dataset(dataset_id)`` finds the dataset when
``MINARI_DATASETS_PATH`` names that folder. Minari writes under that variable's folder
only, so the recording points it at a hidden temporary folder inside ``out`` and moves
the finished dataset into place (:func:`eval.record.staged`). Dataset ids have no
namespace: a namespace is a folder shared with other datasets, with metadata files of its
own, and the dataset could no longer be moved into place as one folder.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import pz_activetrack
from pz_activetrack.exceptions import ConfigError

from .record import Episode, Recorder, RecordSpec, environment_variable, record_staged

DATASETS_PATH_ENV = "MINARI_DATASETS_PATH"
DATASET_ID = re.compile(r"[-\w]+-v\d+")
INSTALL_HINT = 'pip install -e ".[datasets]" (minari[hdf5])'


def dataset_id_of(name: str) -> str:
    """The Minari dataset id of ``name``: ``-v0`` appended unless it ends in a version."""
    dataset_id = name if re.search(r"-v\d+$", name) else f"{name}-v0"
    if not DATASET_ID.fullmatch(dataset_id):
        raise ConfigError(f"--name {name!r} is not a dataset name: use letters, digits, '_' and '-' (no '/': "
                          "no namespace), optionally ending in -v<version>, e.g. crowd_train-privileged-v0")
    return dataset_id


def record_minari(spec: RecordSpec, out: str | Path, name: str | None = None, overwrite: bool = False,
                  progress: bool = False) -> dict:
    """Record ``spec``'s episodes as the Minari dataset ``name`` (default
    :meth:`RecordSpec.default_name`) in the datasets root ``out``; return what was written.
    An existing dataset is replaced only with ``overwrite``; a failure (a full disk, a
    tracker that cannot act in the env) leaves ``out`` as it was."""
    dataset_id = dataset_id_of(name or spec.default_name())
    return record_staged(spec, out, dataset_id, overwrite, "minari", _require_minari,
                         lambda recorder, tmp: _write(recorder, dataset_id, tmp, progress))


def _require_minari() -> None:
    """Minari and h5py importable, checked before any episode is played."""
    try:
        # optional dependency: the datasets extra; nothing but this writer needs Minari
        import h5py  # noqa: F401
        import minari  # noqa: F401
    except ImportError as exc:
        raise ConfigError(f"--format minari needs Minari with HDF5 ({exc}); install it: {INSTALL_HINT}") from None


def _write(recorder: Recorder, dataset_id: str, root: Path, progress: bool) -> int:
    """Record every episode into a dataset ``dataset_id`` under the datasets root ``root``; the steps written."""
    # optional dependency: the datasets extra (checked by _require_minari)
    import minari
    from minari.data_collector import EpisodeBuffer

    spec, env, metadata, dataset, steps = recorder.spec, recorder.env, {}, None, 0
    with environment_variable(DATASETS_PATH_ENV, str(root)), warnings.catch_warnings():
        # the project has no contact address to give; every other field Minari asks for is given
        warnings.filterwarnings("ignore", message="`author_email` is set to None", category=UserWarning)
        for index, episode in enumerate(recorder.episodes(progress)):
            buffer = EpisodeBuffer(id=index, seed=episode.seed, **_buffer_fields(episode))
            steps += len(episode)
            if dataset is None:
                metadata = recorder.metadata()  # after a reset: the world, and so its robots, exist from then on
                dataset = minari.create_dataset_from_buffers(
                    dataset_id, [buffer], env=env, eval_env=env.spec, algorithm_name=Path(spec.tracker).name,
                    author="pz-activetrack", code_permalink=metadata["code"],
                    description=_description(spec), requirements=[f"pz-activetrack=={pz_activetrack.__version__}"],
                    jpeg_encoding=False)
            else:
                dataset.update_dataset_from_buffer([buffer])
        dataset.storage.update_metadata({"pz_activetrack": metadata})
    return steps


def _buffer_fields(episode: Episode) -> dict:
    return {"observations": episode.observations, "actions": episode.actions, "rewards": episode.rewards.tolist(),
            "terminations": episode.terminations.tolist(), "truncations": episode.truncations.tolist(),
            "infos": episode.infos}


def _description(spec: RecordSpec) -> str:
    target = spec.target or f"{spec.setup}'s own target"
    return (f"pz-activetrack: the {Path(spec.tracker).name} tracker ({spec.action_type} actions for a baseline) "
            f"following {target} in {spec.setup}, {spec.episodes} episodes from seed {spec.seed_start}. "
            "Observations: the tracker's camera images, lossless; infos: the tracker's infos and the per-frame "
            "ground truth (target_bbox_px, robot_poses, state); see metadata['pz_activetrack'] and "
            "docs/datasets.md.")

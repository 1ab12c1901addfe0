"""``python -m eval record --format lerobot``: a LeRobot dataset holds what the env produced
(frames, actions, boxes, infos), and an existing dataset is kept without ``--overwrite``.

Runs where LeRobot's dataset library is installed, its own venv (``scripts/compat.sh lerobot``
builds ``.venv-compat/lerobot`` and runs this file there); skipped elsewhere. Two short
crowd_train episodes (30 steps) of the privileged baseline are recorded once for the
module; the comparison plays the same seeds through :class:`eval.runner.EpisodeRunner`.
That the main venv refuses ``--format lerobot`` is a case of tests/test_cli_errors.py."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from eval.__main__ import main
from eval.record import DATASET_SEED_START, RecordSpec
from eval.record_lerobot import ACTION_KEY, IMAGE_KEY, METADATA_FILE, lerobot_dataset_class, record_lerobot
from pz_activetrack.exceptions import RunExistsError

sys.path.insert(0, str(Path(__file__).parent))
from played_episode import played_episode  # noqa: E402

pytest.importorskip("ledataset", reason="LeRobot's dataset library, in its own venv: scripts/compat.sh lerobot")
datasets = pytest.importorskip("datasets")
torch = pytest.importorskip("torch")

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "datasets.md"
SETUP, STEPS, EPISODES = "crowd_train", 30, 2
DATASET = "crowd_train-privileged"  # the name docs/datasets.md's LeRobot loader example reads
RECORD = ["record", "--tracker", "privileged", "--setup", SETUP, "--max-cycles", str(STEPS), "--format", "lerobot",
          "--quiet"]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("lerobot")
    with pytest.MonkeyPatch.context() as patch:
        # loading converts the parquet files into Hugging Face's cache: a temporary one, not the user's
        patch.setattr(datasets.config, "HF_DATASETS_CACHE", str(folder / "hf-cache"))
        spec = RecordSpec("privileged", SETUP, episodes=EPISODES, env_overrides={"max_cycles": STEPS})
        yield folder, record_lerobot(spec, folder / "datasets")


@pytest.fixture(scope="module")
def dataset(recorded):
    _, result = recorded
    return lerobot_dataset_class()(result["dataset_id"], root=result["path"], video_backend="pyav")


def _image(tensor) -> np.ndarray:
    """LeRobot's image tensor (channels first, float in [0, 1]) as the env's (64, 64, 3) uint8."""
    return (tensor * 255).round().to(torch.uint8).permute(1, 2, 0).numpy()


def test_the_dataset_holds_what_the_env_produced(recorded, dataset):
    _, result = recorded
    assert (result["dataset_id"], result["episodes"], dataset.num_episodes) == (DATASET, EPISODES, EPISODES)
    made = json.loads((Path(result["path"]) / METADATA_FILE).read_text(encoding="utf-8"))
    assert made["seeds"] == [DATASET_SEED_START, DATASET_SEED_START + 1] and made["seeds_shared_with"] == []
    assert made["setup"] == SETUP and made["tracker"]["spec"] == "privileged" and made["format"] == "lerobot"
    assert made["env_config"]["max_cycles"] == STEPS and len(made["robots"]) == 5
    assert dataset.features[IMAGE_KEY]["dtype"] == "image"  # PNG, lossless
    columns = dataset.hf_dataset.with_format(None)[:]  # the stored values as Python values: float64 stays exact
    for index, seed in enumerate(made["seeds"]):
        direct, episode = played_episode(SETUP, STEPS, seed), dataset.meta.episodes[index]
        start, stop = episode["dataset_from_index"], episode["dataset_to_index"]
        steps = len(direct["actions"])  # one frame per step: the observation acted on, not the last one
        assert stop - start == steps == episode["length"]

        def stored(key, dtype, rows=slice(start, stop)):
            return np.array(columns[key][rows], dtype)

        frames = np.stack([_image(dataset[i][IMAGE_KEY]) for i in range(start, stop)])
        np.testing.assert_array_equal(frames, direct["frames"][:steps])
        np.testing.assert_array_equal(stored(ACTION_KEY, np.int64).reshape(steps), direct["actions"])
        np.testing.assert_array_equal(stored("info.target_bbox_px", np.int64), direct["boxes"][:steps])
        for key in ("distance_error", "angle_error", "target_pixels", "target_visible_fraction"):
            np.testing.assert_array_equal(stored(f"info.{key}", np.float64).reshape(steps),
                                          [info[key] for info in direct["infos"][:steps]])
        np.testing.assert_allclose(stored("next.reward", np.float64).reshape(steps),
                                   [i["reward_distance"] + i["reward_angle"] for i in direct["infos"][1:]])
        assert stored("info.robot_poses", np.float64).shape == (steps, 5, 3)
        done = stored("next.truncated", bool) | stored("next.terminated", bool)
        assert done[-1] and not done[:-1].any()
        assert (stored("episode_index", np.int64) == index).all()


def test_an_existing_dataset_is_kept_without_overwrite(recorded, capsys):
    folder, result = recorded
    path = Path(result["path"])
    before = {p: (p.stat().st_mtime_ns, p.read_bytes() if p.is_file() else None) for p in path.rglob("*")}
    spec = RecordSpec("privileged", SETUP, episodes=1, env_overrides={"max_cycles": 3})
    with pytest.raises(RunExistsError, match="--overwrite"):
        record_lerobot(spec, result["root"])
    with pytest.raises(SystemExit) as exc:
        main([*RECORD, "--episodes", "1", "--out", result["root"]])
    lines = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and len(lines) == 1 and "--overwrite" in lines[0], lines
    assert {p: (p.stat().st_mtime_ns, p.read_bytes() if p.is_file() else None) for p in path.rglob("*")} == before
    assert sorted(p.name for p in Path(result["root"]).iterdir()) == [DATASET]  # no temporary folder left


def _loader_example() -> str:
    text = DOCS.read_text(encoding="utf-8")
    match = re.search(r"<!-- tested by tests/test_record_lerobot.py -->\s*```python\n(.*?)```", text, re.S)
    assert match, "docs/datasets.md lost its tested LeRobot loader example"
    return match.group(1)


def test_the_loader_example_of_the_docs_runs(recorded, monkeypatch, capsys):
    folder, _ = recorded
    monkeypatch.chdir(folder)  # the example reads datasets/crowd_train-privileged
    monkeypatch.setattr(datasets.config, "HF_DATASETS_CACHE", str(folder / "hf-cache"))
    exec(compile(_loader_example(), str(DOCS), "exec"), {})
    assert SETUP in capsys.readouterr().out

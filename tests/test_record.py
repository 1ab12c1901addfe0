"""``python -m eval record``: a Minari dataset holds what the env produced (frames, actions,
boxes, infos), replays from its recorded seeds, and bad input leaves nothing behind.

Two short crowd_train episodes (30 steps) of the privileged baseline are recorded once
for the module; the comparison plays the same seeds through :class:`eval.runner.EpisodeRunner`."""

from __future__ import annotations

import errno
import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces

from eval.__main__ import main
from eval.record import DATASET_SEED_START, RecordSpec, fits
from eval.record_minari import dataset_id_of, record_minari
from eval.runner import EVAL_SEED_START
from pz_activetrack.exceptions import ConfigError

sys.path.insert(0, str(Path(__file__).parent))
from played_episode import played_episode  # noqa: E402

minari = pytest.importorskip("minari", reason="the datasets extra: pip install -e '.[datasets]'")
pytest.importorskip("h5py")

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "datasets.md"
SETUP, STEPS, EPISODES = "crowd_train", 30, 2
DATASET = "crowd_train-privileged-v0"  # the name docs/datasets.md's loader example reads
RECORD = ["record", "--tracker", "privileged", "--setup", SETUP, "--max-cycles", str(STEPS), "--quiet"]


def _spec(**changes) -> RecordSpec:
    return RecordSpec(**{"tracker": "privileged", "setup": SETUP, "episodes": EPISODES,
                         "env_overrides": {"max_cycles": STEPS}, **changes})


def _contents(folder: Path) -> list[str]:
    """Every path under ``folder`` (hidden ones too), relative to it."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) if folder.exists() else []


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("datasets")
    result = record_minari(_spec(), root)
    return root, result


@pytest.fixture
def dataset(recorded, monkeypatch):
    root, result = recorded
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return minari.load_dataset(result["dataset_id"])


def test_the_dataset_holds_what_the_env_produced(recorded, dataset):
    _, result = recorded
    assert (result["dataset_id"], result["episodes"], dataset.total_episodes) == (DATASET, EPISODES, EPISODES)
    made = dataset.storage.metadata["pz_activetrack"]
    assert made["seeds"] == [DATASET_SEED_START, DATASET_SEED_START + 1] and made["seeds_shared_with"] == []
    assert made["setup"] == SETUP and made["tracker"]["spec"] == "privileged"
    assert made["env_config"]["max_cycles"] == STEPS and made["env_config"]["world"]["distractors"] == 3
    assert len(made["robots"]) == 5  # tracker, target, three distractors
    seeds = [m["seed"] for m in dataset.storage.get_episode_metadata(range(EPISODES))]
    assert seeds == made["seeds"]
    for episode, seed in zip(dataset.iterate_episodes(), seeds, strict=True):
        direct = played_episode(SETUP, STEPS, seed)
        assert episode.observations.dtype == np.uint8 and episode.observations.shape[1:] == (64, 64, 3)
        np.testing.assert_array_equal(episode.observations, direct["frames"])  # lossless
        np.testing.assert_array_equal(episode.actions, direct["actions"])
        np.testing.assert_array_equal(episode.infos["target_bbox_px"], direct["boxes"])
        assert len(episode) == len(direct["actions"]) and len(episode.observations) == len(episode) + 1
        for key in ("distance_error", "angle_error", "target_pixels", "target_visible_fraction"):
            np.testing.assert_array_equal(episode.infos[key], [info[key] for info in direct["infos"]])
        np.testing.assert_allclose(episode.rewards,
                                   [i["reward_distance"] + i["reward_angle"] for i in direct["infos"][1:]])
        assert episode.infos["robot_poses"].shape == (len(episode) + 1, 5, 3)
        assert episode.truncations[-1] or episode.terminations[-1]
        visible = episode.infos["target_pixels"] > 0
        assert (episode.infos["target_bbox_px"][~visible] == -1).all()
        assert (episode.infos["target_bbox_px"][visible][:, 2:] > 0).all()


def test_a_recorded_episode_replays_from_its_seed(dataset):
    episode = dataset[1]
    seed = dataset.storage.metadata["pz_activetrack"]["seeds"][1]
    env = dataset.recover_environment()
    try:
        observation, info = env.reset(seed=seed)
        np.testing.assert_array_equal(observation, episode.observations[0])
        for t, action in enumerate(episode.actions):
            observation, reward, terminated, truncated, info = env.step(action)
            np.testing.assert_array_equal(observation, episode.observations[t + 1])
            np.testing.assert_array_equal(info["robot_poses"], episode.infos["robot_poses"][t + 1])
            assert reward == episode.rewards[t]
    finally:
        env.close()


def _loader_example() -> str:
    text = DOCS.read_text(encoding="utf-8")
    match = re.search(r"<!-- tested by tests/test_record.py -->\s*```python\n(.*?)```", text, re.S)
    assert match, "docs/datasets.md lost its tested loader example"
    return match.group(1)


def test_the_loader_example_of_the_docs_runs(dataset, capsys):
    exec(compile(_loader_example(), str(DOCS), "exec"), {})
    assert SETUP in capsys.readouterr().out


def _error_line(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


@pytest.mark.fast
def test_an_unknown_format_is_a_one_line_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*RECORD, "--format", "parquet", "--out", str(tmp_path / "out")])
    assert exc.value.code == 2 and "parquet" in _error_line(capsys)
    assert not (tmp_path / "out").exists()


def test_an_existing_dataset_is_kept_without_overwrite(recorded, capsys):
    root, result = recorded
    before = {p: p.stat().st_mtime_ns for p in Path(result["path"]).rglob("*")}
    with pytest.raises(SystemExit) as exc:
        main([*RECORD, "--out", str(root)])
    assert exc.value.code == 2 and "--overwrite" in _error_line(capsys)
    assert {p: p.stat().st_mtime_ns for p in Path(result["path"]).rglob("*")} == before


def test_overwrite_replaces_a_dataset(tmp_path, monkeypatch):
    for steps, action_type in ((5, "discrete"), (3, "continuous")):
        assert main([*RECORD, "--episodes", "1", "--max-cycles", str(steps), "--action-type", action_type,
                     "--overwrite", "--name", "short", "--out", str(tmp_path)]) == 0
    assert [p for p in _contents(tmp_path) if "/" not in p] == ["short-v0"]
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    replaced = minari.load_dataset("short-v0")
    assert replaced.total_steps == 3
    actions = replaced[0].actions
    assert actions.shape == (3, 2) and actions.dtype == np.float32


def test_a_full_disk_leaves_nothing_behind(tmp_path, monkeypatch, capsys):
    from minari.dataset._storages.hdf5_storage import HDF5Storage

    write = HDF5Storage.update_episodes

    def full_after_the_first_episode(self, episodes):
        if self.total_episodes >= 1:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return write(self, episodes)

    monkeypatch.setattr(HDF5Storage, "update_episodes", full_after_the_first_episode)
    variable = os.environ.get("MINARI_DATASETS_PATH")
    old = tmp_path / "kept"  # a root with a dataset in it
    assert main([*RECORD, "--episodes", "1", "--max-cycles", "3", "--out", str(old)]) == 0
    kept = _contents(old)
    for root, extra in ((tmp_path / "new" / "datasets", []), (old, ["--overwrite"])):
        with pytest.raises(SystemExit) as exc:
            main([*RECORD, "--episodes", "2", "--max-cycles", "3", *extra, "--out", str(root)])
        assert exc.value.code == 2 and os.strerror(errno.ENOSPC) in _error_line(capsys)
    assert not (tmp_path / "new").exists()
    assert _contents(old) == kept  # the older dataset is as it was, and no temporary folder is left
    assert os.environ.get("MINARI_DATASETS_PATH") == variable


def test_a_missing_tracker_is_a_one_line_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["record", "--tracker", str(tmp_path / "nowhere"), "--setup", SETUP, "--out", str(tmp_path / "out")])
    assert exc.value.code == 2 and "nowhere" in _error_line(capsys)
    assert not (tmp_path / "out").exists()


def test_a_tracker_that_cannot_act_in_the_env_writes_nothing(tmp_path):
    pytest.importorskip("torch", reason="a learned tracker needs the train extra")
    discrete = str(ROOT / "trackers" / "setup1_discrete_td")
    spec = _spec(tracker=discrete, setup="setup1", env_overrides={"max_cycles": 3, "action_type": "continuous"})
    with pytest.raises(ConfigError, match="cannot act in this env"):
        record_minari(spec, tmp_path / "out")
    assert not (tmp_path / "out").exists()


@pytest.mark.fast
def test_names_and_seeds():
    assert dataset_id_of("crowd_train-privileged") == "crowd_train-privileged-v0"
    assert dataset_id_of("mine-v3") == "mine-v3"
    for bad in ("a/b", "a b", ""):
        with pytest.raises(ConfigError):
            dataset_id_of(bad)
    assert RecordSpec("trackers/setup1_discrete_td", "setup2", target="switching").default_name() == (
        "setup2-setup1_discrete_td-switching")
    assert RecordSpec("privileged", episodes=100).shared_seeds() == []
    assert RecordSpec("privileged", seed_start=EVAL_SEED_START).shared_seeds() == ["evaluation"]
    assert RecordSpec("privileged", seed_start=0).shared_seeds() == ["training"]
    with pytest.raises(ConfigError, match="team setup"):
        RecordSpec("privileged", "teams_2v2")


@pytest.mark.fast
def test_actions_are_checked_against_the_kind_of_space():
    discrete, box = spaces.Discrete(25), spaces.Box(-1, 1, (2,), np.float32)
    assert fits(discrete, 3) and fits(discrete, np.int64(24)) and not fits(discrete, 3.0)
    assert not fits(discrete, np.array([0.1, 0.2], np.float32)) and not fits(discrete, 25)
    assert fits(box, np.array([0.1, -0.2])) and fits(box, np.array([0.1, 0.2], np.float32))
    assert not fits(box, 7) and not fits(box, np.array([0.1, 0.2, 0.3]))

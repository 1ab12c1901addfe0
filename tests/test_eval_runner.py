"""The evaluation runner and the tables mode, on tiny checkpoints and short episodes."""

from __future__ import annotations

import csv
import json
import shutil

import pytest

from eval.runner import evaluate
from eval.tables import COLUMNS, TABLES, build_tables, write_tables
from train.config import TrainConfig
from train.run import train

SHORT = {"max_cycles": 8}


@pytest.fixture(scope="module")
def tiny_trackers(tmp_path_factory):
    """trackers/setup1_<action>_<reward> for all six, from two tiny training runs."""
    root = tmp_path_factory.mktemp("trackers")
    for action_type in ("discrete", "continuous"):
        run = root / f"run_{action_type}"
        train(TrainConfig(n_steps=64, batch_size=32, n_epochs=1, timesteps=64, action_type=action_type), run,
              progress=False)
        for reward in ("negative", "hint", "td"):
            dst = root / f"setup1_{action_type}_{reward}"
            dst.mkdir()
            for name in ("model.zip", "config.json"):
                shutil.copyfile(run / name, dst / name)
    return root


def test_tables_have_all_tables_rows_and_columns(tiny_trackers, tmp_path):
    rows = build_tables(tiny_trackers, episodes=1, env_overrides=SHORT)
    assert [r["table"] for r in rows[::8]] == ["II", "III", "IV", "V", "VI", "VI-discrete"]
    for table in TABLES:
        assert [r["row"] for r in rows if r["table"] == table] == [
            "negative", "hint", "td", "random", "privileged", "passive", "csrt", "kcf"]
    ii_td = next(r for r in rows if r["table"] == "II" and r["row"] == "td")
    assert (ii_td["paper_distance_error_m"], ii_td["paper_steps_per_episode"]) == (0.009, 969)
    assert all(r["paper_steps_per_episode"] is None for r in rows if r["table"] == "VI-discrete")
    assert all(1 <= r["steps_per_episode"] <= 8 for r in rows)
    write_tables(rows, tmp_path, episodes=1)
    with open(tmp_path / "tables.csv") as handle:
        table = list(csv.DictReader(handle))
    assert list(table[0]) == COLUMNS and len(table) == 48
    assert json.loads((tmp_path / "tables.json").read_text())["rows"][0]["table"] == "II"
    markdown = (tmp_path / "tables.md").read_text()
    assert markdown.count("### Table") == 6 and "Proposed (TD)" in markdown


def test_results_do_not_depend_on_the_number_of_processes():
    one = evaluate("passive", "setup2", episodes=4, processes=1, env_overrides={"max_cycles": 30})
    two = evaluate("passive", "setup2", episodes=4, processes=2, env_overrides={"max_cycles": 30})
    assert one == two
    assert [e["seed"] for e in one["per_episode"]] == [1_000_000, 1_000_001, 1_000_002, 1_000_003]


@pytest.mark.fast
def test_unknown_tracker_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="neither a baseline"):
        evaluate(str(tmp_path / "nothing"), "setup1", episodes=1)


def test_tables_are_written_after_every_row_and_resume(tiny_trackers, tmp_path, monkeypatch):
    import eval.tables as tables

    first = build_tables(tiny_trackers, episodes=1, env_overrides=SHORT, tables=["II"], out=tmp_path,
                         progress=False)
    saved = json.loads((tmp_path / "tables.json").read_text())
    assert len(saved["rows"]) == 8 and saved["episodes"] == 1 and saved["env_overrides"] == SHORT

    def no_more_evaluations(*args, **kwargs):
        raise AssertionError("resume re-evaluated a finished row")

    monkeypatch.setattr(tables, "evaluate", no_more_evaluations)
    again = build_tables(tiny_trackers, episodes=1, env_overrides=SHORT, tables=["II"], out=tmp_path,
                         resume=True, progress=False)
    assert again == first
    (tmp_path / "tables.md").unlink()  # rows taken over, none evaluated: the tables are still written whole
    build_tables(tiny_trackers, episodes=1, env_overrides=SHORT, tables=["II"], out=tmp_path, resume=True,
                 progress=False)
    assert json.loads((tmp_path / "tables.json").read_text())["rows"] == saved["rows"]
    assert (tmp_path / "tables.md").read_text().count("\n| ") == 8 + 1  # header row + 8 rows
    with pytest.raises(AssertionError, match="re-evaluated"):  # other settings: nothing is reused
        build_tables(tiny_trackers, episodes=2, env_overrides=SHORT, tables=["II"], out=tmp_path, resume=True,
                     progress=False)
    with pytest.raises(ValueError, match="unknown tables"):
        build_tables(tiny_trackers, tables=["VII"])


def test_target_specs_swap_the_target(tmp_path):
    from pz_activetrack.policies.targets import make_target, target_label
    from scripted_targets import ConstantWheels, SwitchingWheels

    assert make_target(None) is None and make_target("setup") is None
    assert isinstance(make_target("switching"), SwitchingWheels)
    assert isinstance(make_target("scripted_targets:ConstantWheels"), ConstantWheels)
    assert target_label("scripted_targets:ConstantWheels") == "ConstantWheels"
    with pytest.raises(ValueError, match="unknown target"):
        make_target("nonsense")
    with pytest.raises(ValueError, match="cannot import"):
        make_target("scripted_targets:NoSuchPolicy")
    # a target that stands still in setup 1's world: the privileged tracker closes in and stays
    still = evaluate("privileged", "setup1", episodes=1, env_overrides={"max_cycles": 200},
                     target="tests.still_target:StillTarget")
    moving = evaluate("privileged", "setup1", episodes=1, env_overrides={"max_cycles": 200})
    assert still["target"] == "StillTarget" and moving["target"] == "setup"
    assert still["per_episode"][0]["distance_error_m"] != moving["per_episode"][0]["distance_error_m"]


def test_demo_command_writes_tables_video_and_plots(tiny_trackers, tmp_path):
    import imageio.v2 as imageio

    from eval.__main__ import main

    assert main(["demo", "--trackers", str(tiny_trackers), "--episodes", "1", "--max-cycles", "6",
                 "--out", str(tmp_path)]) == 0
    markdown = (tmp_path / "tables.md").read_text()
    assert "Table II" in markdown and "Table III" in markdown and "Table IV" not in markdown
    assert "Privileged" in markdown and "CSRT" not in markdown  # the fast baselines only
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1
    frames = [f for f in imageio.get_reader(videos[0])]
    steps = json.loads((tmp_path / "video.json").read_text())["steps"]
    assert 1 <= steps <= 6
    assert len(frames) == steps + 1 and frames[0].shape == (480, 800, 3)  # the reset frame + one per step
    for suffix in ("_trajectory.png", "_errors.png"):
        png = videos[0].with_name(videos[0].stem + suffix)
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_run_videos_of_the_worst_episodes(tmp_path, capsys):
    from eval.__main__ import main

    assert main(["run", "--tracker", "random", "--episodes", "3", "--max-cycles", "40", "--videos", "1",
                 "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "result.json").read_text())
    worst = min(result["per_episode"], key=lambda e: (e["steps"], -e["distance_error_m"]))
    assert [m["seed"] for m in result["media"]] == [worst["seed"]]
    assert result["media"][0]["steps"] == worst["steps"]  # the replay for the video is the same episode
    capsys.readouterr()
    with pytest.raises(SystemExit) as stopped:
        main(["run", "--tracker", "random", "--episodes", "1", "--max-cycles", "5", "--videos", "1"])
    assert stopped.value.code == 2 and "need --out" in capsys.readouterr().err

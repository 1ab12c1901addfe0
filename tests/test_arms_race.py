"""The arms race (experiments.arms_race): the hardening's target mix and recipe, the
settings' errors before any work, the summary table, and one short race on the real
simulator that writes its files, keeps every finished step on a rerun and refuses other
settings in its folder."""

from __future__ import annotations

import csv
import dataclasses
import json

import pytest

from experiments import arms_race as race_module
from experiments.arms_race import ArmsRaceCommand, arms_race, check_target, main, summary_table
from experiments.escape_search import POLICY, EscapeSearchCommand
from experiments.exploit import ExploitCommand
from pz_activetrack.envs.setups import get_setup
from pz_activetrack.exceptions import ConfigError, RunExistsError, RunNotFoundError
from pz_activetrack.policies.targets import MixedTarget, make_target
from pz_activetrack.tools import home
from scripted_targets import ObstacleCourse, ObstacleHugger


@pytest.mark.fast
def test_the_hardening_mix_holds_every_target_so_far_and_the_levels_own():
    command = ArmsRaceCommand()
    scripted = get_setup(command.train_setup).target
    assert command.hardening_targets([]) == f"mix:crowd_adversary,{scripted}"
    assert command.hardening_targets(["r/round_1/search/target", "r/round_2/search/target"]) == \
        f"mix:crowd_adversary,r/round_1/search/target,r/round_2/search/target,{scripted}"
    assert ArmsRaceCommand(targets=(scripted, "crowd_adversary")).hardening_targets(["t"]) == \
        f"mix:{scripted},crowd_adversary,t"  # each once
    assert ArmsRaceCommand(train_setup="setup2", targets=()).hardening_targets(["t"]) == \
        f"mix:t,{get_setup('setup2').target}"


@pytest.mark.fast
def test_a_found_targets_folder_works_inside_the_mix(tmp_path):
    found = tmp_path / "race" / "round_1" / "search" / "target"
    found.mkdir(parents=True)
    (found / "config.json").write_text(json.dumps({"policy": POLICY, "params": {"speed": 0.4}}))
    mix = ArmsRaceCommand().hardening_targets([str(found)])
    policy = make_target(home.resolve_target(mix))
    assert isinstance(policy, MixedTarget)
    assert [type(p) for p in policy.policies] == [ObstacleHugger, ObstacleHugger, ObstacleCourse]
    assert policy.policies[1].params.speed == 0.4


@pytest.mark.fast
def test_a_round_hardens_as_the_shipped_hardened_tracker_was_trained():
    """Round 1 of the default race against the shipped targets only is the recipe of
    trackers/crowd_hardened, field for field."""
    command = ArmsRaceCommand()
    shipped = json.loads((home.trackers_dir() / "crowd_hardened" / "config.json").read_text())
    assert command.imitation_config(command.hardening_targets([])).to_dict() == shipped["imitation"]["config"]


@pytest.mark.fast
def test_the_best_response_is_experiment_exploits_unless_told_otherwise(tmp_path):
    command = ArmsRaceCommand(out=tmp_path)
    exploit = ExploitCommand()
    assert (command.generations, command.episodes, command.train_setup, command.eval_setup) == \
        (exploit.generations, exploit.episodes, exploit.train_setup, exploit.eval_setup)
    assert command.search_command("t", tmp_path).settings() == \
        EscapeSearchCommand(tracker="t", setup=exploit.train_setup).settings()
    small = ArmsRaceCommand(search_population=2, search_elite=1, search_episodes=1)
    settings = small.search_command("t", tmp_path).settings()
    assert (settings["population"], settings["elite"], settings["episodes"]) == (2, 1, 1)
    assert small.exploit_command("t", tmp_path).search_command("t").settings() == settings


@pytest.mark.fast
def test_with_the_default_search_a_round_calls_exploitability_unchanged(tmp_path, monkeypatch):
    """Wiring only (the simulator test below runs the smaller search): the ExploitCommand a
    round hands experiments.exploit is the one its command line would build."""
    calls = []
    monkeypatch.setattr(race_module, "exploitability", lambda command, progress: calls.append(command) or {})
    command = ArmsRaceCommand(generations=3, episodes=7, processes=2, out=tmp_path)
    race_module.best_response(command, "trackers/t", tmp_path / "round_1", progress=False)
    assert calls == [ExploitCommand(tracker="trackers/t", generations=3, episodes=7, processes=2,
                                    out=tmp_path / "round_1", quiet=True)]


@pytest.mark.fast
@pytest.mark.parametrize(("fields", "message"), [
    ({"rounds": 0}, r"--rounds must be >= 1, got 0"),
    ({"generations": 0}, "--generations"),
    ({"episodes": 0}, "--episodes"),
    ({"processes": 0}, "--processes"),
    ({"iterations": 0}, "iterations must be an int >= 1"),
    ({"steps_per_iteration": 0}, "steps_per_iteration must be an int >= 1"),
    ({"expert_safe_distance_m": 0.0}, "expert_safe_distance_m must be None or > 0"),
    ({"search_population": 2}, r"best response's search .*--elite must be in \[1, --population\)"),
    ({"targets": ("mix:crowd_adversary,constant",)}, "one target per argument"),
    ({"out": "runs/a,b"}, "a comma in the folder"),
])
def test_bad_settings_are_config_errors(fields, message):
    with pytest.raises(ConfigError, match=message):
        ArmsRaceCommand(**fields)


@pytest.mark.fast
def test_a_missing_tracker_or_target_is_an_error_before_anything_is_written(tmp_path):
    out = tmp_path / "race"
    with pytest.raises(RunNotFoundError, match="is not a folder or model.zip"):
        arms_race(ArmsRaceCommand(tracker=str(tmp_path / "none"), out=out), progress=False)
    with pytest.raises(ConfigError, match="--targets no_such_target: no such target"):
        arms_race(ArmsRaceCommand(tracker="setup1_discrete_td", targets=("no_such_target",), out=out),
                  progress=False)
    with pytest.raises(ConfigError, match="cannot import"):
        check_target("no_such_module:Policy")
    assert check_target("crowd_adversary") == str(home.targets_dir() / "crowd_adversary")
    assert not out.exists()


@pytest.mark.fast
def test_the_command_line_reports_a_missing_tracker_in_one_line(tmp_path, capsys):
    out = tmp_path / "race"
    with pytest.raises(SystemExit) as exit_info:
        main(["--tracker", "no_such_tracker", "--out", str(out)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"{race_module.PROG}: error:") and "\n" not in err and "no_such_tracker" in err
    with pytest.raises(SystemExit) as exit_info:
        main(["--rounds", "0", "--out", str(out)])
    assert exit_info.value.code == 2 and "--rounds must be >= 1" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.fast
def test_a_race_of_other_settings_is_refused_and_more_rounds_continue_it(tmp_path):
    out = tmp_path / "race"
    out.mkdir()
    command = ArmsRaceCommand(tracker="setup1_discrete_td", out=out)
    (out / "race.json").write_text(json.dumps({"settings": {**command.settings(), "iterations": 2}, "rounds": []}))
    with pytest.raises(RunExistsError, match=r"other settings \(iterations: 2 -> 4\)"):
        command.check()
    (out / "race.json").write_text(json.dumps({"settings": {**command.settings(), "rounds": 5, "processes": 2},
                                               "rounds": []}))
    assert command.check() == str(home.trackers_dir() / "setup1_discrete_td")


@pytest.mark.fast
def test_the_summary_table_has_a_row_per_round():
    race = {"rounds": [
        {"round": 1, "final": False, "tracker": "trackers/crowd_hardened", "exploitability": 0.47,
         "exploitability_ci95": [0.374, 0.568], "plain_lost_rate": 0.19, "plain_lost_rate_ci95": [0.125, 0.278]},
        {"round": 2, "final": True, "tracker": "runs/race/round_1/tracker", "exploitability": None},
    ]}
    assert summary_table(race).splitlines() == [
        "| round | tracker | exploitability (95 % CI) | plain lost rate (95 % CI) |",
        "|---|---|---|---|",
        "| 1 | trackers/crowd_hardened | 0.47 (0.37-0.57) | 0.19 (0.12-0.28) |",
        "| 2 (final) | runs/race/round_1/tracker | pending | pending |",
    ]


def _mtimes(out) -> dict[str, int]:
    """Modification times of every file of the race but its own summaries."""
    return {str(p.relative_to(out)): p.stat().st_mtime_ns for p in sorted(out.rglob("*"))
            if p.is_file() and not p.name.startswith("race.")}


def test_a_short_race_writes_its_rounds_and_a_rerun_trains_nothing(tmp_path):
    """One round (a one-generation search of two one-episode candidates, a 200-step imitation
    of 60-step episodes, two evaluation episodes per measurement), then the final best response."""
    out = tmp_path / "race"
    command = ArmsRaceCommand(tracker="setup1_discrete_td", targets=("crowd_adversary",), rounds=1, generations=1,
                              search_population=2, search_elite=1, search_episodes=1, episodes=2, iterations=1,
                              steps_per_iteration=200, processes=1, out=out, quiet=True,
                              imitation_env_overrides={"max_cycles": 60})
    race = arms_race(command, progress=False)
    assert race == json.loads((out / "race.json").read_text()) and race["done"]
    first, final = race["rounds"]
    hardened = out / "round_1" / "tracker"
    assert (first["round"], first["final"], final["round"], final["final"]) == (1, False, 2, True)
    assert first["tracker"] == str(home.trackers_dir() / "setup1_discrete_td")
    assert first["hardened"] == final["tracker"] == str(hardened) and "hardened" not in final
    assert (hardened / "model.zip").is_file()
    for row, folder in ((first, out / "round_1"), (final, out / "round_2")):
        exploit = json.loads((folder / "exploit.json").read_text())
        assert exploit["tracker"] == row["tracker"] and exploit["episodes"] == 2
        assert row["exploitability"] == exploit["exploitability"] == exploit["lost"] / 2
        low, high = row["exploitability_ci95"]
        assert 0.0 <= low <= row["exploitability"] <= high <= 1.0
        assert row["target"] == str(folder / "search" / "target") and row["search_env_steps"] > 0
        assert isinstance(make_target(row["target"]), ObstacleHugger)
        plain = json.loads((folder / "plain.json").read_text())
        assert plain["tracker"] == row["tracker"] and plain["target"] == "setup" and len(plain["per_episode"]) == 2
        assert row["plain_lost_rate"] == plain["lost_rate"]
    mix = f"mix:crowd_adversary,{out / 'round_1' / 'search' / 'target'},obstacle_course"
    assert first["hardening_target"] == mix
    config = json.loads((hardened / "config.json").read_text())
    assert config["imitation"]["config"]["target"] == mix and config["imitation"]["config"]["expert_safe_distance_m"]\
        == 0.12
    assert first["imitation_env_steps"] == config["imitation"]["env_steps"] >= 200
    rows = list(csv.DictReader((out / "race.csv").open()))
    assert [r["round"] for r in rows] == ["1", "2"] and rows[0]["hardened"] == str(hardened)
    assert rows[1]["imitation_env_steps"] == "" and float(rows[1]["exploitability"]) == final["exploitability"]
    assert (out / "race.md").read_text().strip() == summary_table(race)

    # the same command again: every step is kept, nothing is searched, trained or evaluated again
    before = _mtimes(out)
    assert arms_race(command, progress=False)["rounds"] == race["rounds"]
    assert _mtimes(out) == before

    # other settings into the same folder are refused before any work
    with pytest.raises(RunExistsError, match=r"expert_safe_distance_m: 0.12 -> 0.1"):
        arms_race(dataclasses.replace(command, expert_safe_distance_m=0.1), progress=False)
    assert _mtimes(out) == before

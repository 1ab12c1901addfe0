"""The benchmark protocol (eval.protocol), its metrics and score cards (eval.scorecard), and
``python -m eval benchmark / compare / leaderboard`` (eval.benchmark, eval.__main__).

The simulator tests play the protocol's Python API restricted to one level and short
episodes (``only_levels``, ``env_overrides``, which the card records as deviations); the
command line always plays the whole protocol.
"""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from eval.__main__ import benchmark_main, main
from eval.benchmark import BenchmarkRunner, describe_tracker, run_benchmark
from eval.protocol import (
    EPISODES,
    LEARNED_TARGETS,
    QUICK_EPISODES,
    RESERVED_SEED_RANGES,
    SeedRange,
    definition,
    protocol_levels,
    protocol_seeds,
)
from eval.runner import EVAL_SEED_START, VALIDATION_SEED_START
from eval.scorecard import (
    StepRecord,
    build_card,
    check_comparable,
    contact_kind,
    episode_scores,
    leaderboard,
    level_metrics,
    load_card,
)
from experiments.adversary import AdversaryConfig
from experiments.exploit import EXPLOIT_SEED
from experiments.seeds import SeedsConfig
from experiments.sweep import SweepConfig
from pz_activetrack.envs.setups import LADDER, PAPER_SETUPS
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.tools.home import HOME_ENV
from train.config import TrainConfig

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "trackers" / "setup1_discrete_td"
EXAMPLE = "examples.benchmark_tracker:RedBlobTracker"
SEED_CODE = ("train", "experiments", "eval", "pz_activetrack", "benchmarks", "scripts")


def _covered(seed: int) -> list[str]:
    return [r.name for r in RESERVED_SEED_RANGES if r.start <= seed < r.stop]


def _seed_constants() -> list[tuple[str, str, int]]:
    """Every module-level ``*SEED*`` integer constant of the code: (file, name, value)."""
    found = []
    for package in SEED_CODE:
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.parse(path.read_text()).body:
                targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(
                    node, ast.AnnAssign) and node.value is not None else []
                for target in targets:
                    if isinstance(target, ast.Name) and "SEED" in target.id.upper():
                        try:
                            value = ast.literal_eval(node.value)
                        except ValueError:
                            continue
                        if isinstance(value, int) and not isinstance(value, bool):
                            found.append((str(path.relative_to(ROOT)), target.id, value))
    return found


@pytest.mark.fast
def test_protocol_seeds_are_disjoint_from_every_training_and_validation_seed():
    seeds = protocol_seeds(EPISODES)
    assert (seeds.start, seeds.stop) == (EVAL_SEED_START, EVAL_SEED_START + 100)
    assert not any(r.overlaps(seeds) for r in RESERVED_SEED_RANGES)
    constants = _seed_constants()
    assert ("experiments/exploit.py", "EXPLOIT_SEED", EXPLOIT_SEED) in constants  # the scan sees them
    for file, name, value in constants:  # each seed constant is the protocol's start or in a reserved range
        assert value == EVAL_SEED_START or _covered(value), f"{file}: {name} = {value} is in no declared seed range"
    training = next(r for r in RESERVED_SEED_RANGES if r.name == "training")
    train = TrainConfig()
    # a training seeds the first reset of each env copy: seed + copy index
    assert training.overlaps(SeedRange("t", train.seed, train.seed + train.n_envs, "")) and \
        not seeds.overlaps(SeedRange("t", train.seed, train.seed + train.n_envs, ""))
    adversary = AdversaryConfig()
    round_seeds = [adversary.seed + 1000 * r + k for r in range(1, adversary.rounds + 1) for k in (0, 1)]
    for seed in [*SeedsConfig().seeds, SweepConfig().seed, EXPLOIT_SEED, *round_seeds]:
        assert _covered(seed) == ["training"], seed
    validation = SeedRange("v", VALIDATION_SEED_START, VALIDATION_SEED_START + SweepConfig().val_episodes, "")
    assert not validation.overlaps(seeds) and _covered(validation.stop - 1) == ["validation"]
    recorded = definition(EPISODES)["seeds"]
    assert recorded["start"] == EVAL_SEED_START and len(recorded["disjoint_from"]) == len(RESERVED_SEED_RANGES)


@pytest.mark.fast
def test_protocol_levels_are_the_paper_setups_the_ladder_and_the_named_targets(tmp_path):
    (tmp_path / "adversary" / "model.zip").parent.mkdir()
    (tmp_path / "adversary" / "model.zip").write_bytes(b"")
    (tmp_path / "adversary" / "config.json").write_text(json.dumps({"setup": "setup2"}))
    (tmp_path / "hider").mkdir()  # a parametrised policy, trained on a level's training split
    (tmp_path / "hider" / "config.json").write_text(json.dumps({"policy": "m:C", "setup": "crowd_train"}))
    (tmp_path / "notes").mkdir()  # no model
    (tmp_path / "notes" / "config.json").write_text(json.dumps({"setup": "setup2"}))
    (tmp_path / "round_2").mkdir()  # a target the protocol does not name: no level
    (tmp_path / "round_2" / "config.json").write_text(json.dumps({"policy": "m:C", "setup": "crowd_train"}))
    levels = protocol_levels(tmp_path, names=("adversary", "hider"))
    assert [v.name for v in levels] == [*PAPER_SETUPS, *LADDER, "adversary", "hider"]
    assert (levels[-2].setup, levels[-2].target) == ("setup2", str(tmp_path / "adversary"))
    assert (levels[-1].setup, levels[-1].target) == ("crowd_test", str(tmp_path / "hider"))
    for missing in ("notes", "gone"):
        with pytest.raises(ConfigError, match=f"learned target '{missing}'.*restore the shipped target"):
            protocol_levels(tmp_path, names=("adversary", missing))
    # v1's own: the three shipped adversaries, whatever else targets/ holds (the arms race's rounds)
    shipped = protocol_levels(ROOT / "targets")
    assert [v.name for v in shipped][len(PAPER_SETUPS) + len(LADDER):] == list(LEARNED_TARGETS)
    assert {v.name: v.setup for v in shipped if v.target} == {
        "adversary_discrete_negative": "setup1", "crowd_adversary": "crowd_test", "obstacles_adversary": "obstacles"}
    assert (ROOT / "targets" / "crowd_adversary_r2").is_dir()
    # results name a shipped target by its path in the home, the same in every checkout
    assert {v.as_dict()["target"] for v in shipped if v.target} == {f"targets/{n}" for n in LEARNED_TARGETS}
    assert levels[-1].as_dict()["target"] == str(tmp_path / "hider")  # outside the home: as given


@pytest.mark.fast
def test_tracking_and_collision_metrics_of_a_hand_made_record():
    records = [
        StepRecord(700, 0.05, 0.1),  # in view, in the band: tracked
        StepRecord(700, 0.15, 0.1),  # outside the band |d - 0.2| <= 0.1
        StepRecord(5, 0.00, 0.0, ("robot",)),  # too few target pixels (lost_min_pixels 8); touching the target
        StepRecord(8, 0.10, 0.2, ("obstacle", "wall")),  # the band and the pixel threshold are inclusive
    ]
    scores = episode_scores(records, max_cycles=5, lost_min_pixels=8)
    assert scores == {"tracked_steps": 2, "tracking_rate": 0.4, "collided": True, "collision_steps": 2,
                      "collided_with": ["obstacle", "robot", "wall"]}
    clean = episode_scores([StepRecord(1, 0.0, 0.0)], max_cycles=1, lost_min_pixels=0)
    assert clean == {"tracked_steps": 1, "tracking_rate": 1.0, "collided": False, "collision_steps": 0,
                     "collided_with": []}
    assert episode_scores([StepRecord(0, 0.0, 0.0)], max_cycles=1, lost_min_pixels=0)["tracked_steps"] == 0
    robots = {"tracker_0", "target_0", "distractor_0"}
    assert [contact_kind(n, robots) for n in ("floor", "target_0", "distractor_0", "wall_2", "obstacle", "lamp")] == \
        [None, "robot", "robot", "wall", "obstacle", "other"]
    with pytest.raises(ValueError):
        episode_scores(records, max_cycles=3, lost_min_pixels=8)


def _episode(seed: int, rate: float, success: bool = True, collided: bool = False) -> dict:
    return {"seed": seed, "steps": 1000 if success else 400, "distance_error_m": 0.05, "angle_error_rad": 0.1,
            "lost": not success, "success": success, "return": 0.0, "tracked_steps": int(rate * 1000),
            "tracking_rate": rate, "collided": collided, "collision_steps": int(collided), "collided_with": []}


@pytest.mark.fast
def test_rates_of_0_and_1_get_intervals_inside_0_1():
    for success in (True, False):
        m = level_metrics([_episode(EVAL_SEED_START + i, float(success), success, collided=not success)
                           for i in range(5)])
        for key in ("success_rate", "collision_rate", "lost_rate", "tracking_rate"):
            low, high = m[key + "_ci95"]
            assert 0.0 <= low <= m[key] <= high <= 1.0, (key, m)
        assert m["success_rate_ci95"][1] - m["success_rate_ci95"][0] > 0.4  # 5 episodes say little
    m = level_metrics([_episode(EVAL_SEED_START + i, r) for i, r in enumerate((0.9, 1.0, 1.0))])
    assert m["tracking_rate_ci95"][1] == 1.0 and m["tracking_rate_ci95"][0] < 0.97  # the t interval, clipped
    lost_one = [_episode(EVAL_SEED_START + i, 1.0, success=i > 0) for i in range(4)]  # 400, 1000, 1000, 1000 steps
    assert level_metrics(lost_one, max_cycles=1000)["steps_per_episode_ci95"][1] == 1000.0
    assert level_metrics(lost_one)["steps_per_episode_ci95"][1] > 1000.0  # unclipped without the episode length


@pytest.fixture
def few_bootstrap_reps(monkeypatch):
    """Fewer bootstrap replications: these tests check what is compared and written, not the intervals' digits."""
    monkeypatch.setattr("eval.scorecard.BOOTSTRAP_REPS", 200)
    monkeypatch.setattr("eval.scorecard.POI_BOOTSTRAP_REPS", 200)


def _card(name: str, rates: list[float], episodes: int = 4, levels=("setup1", "setup2"), quick: bool = False,
          protocol: str | None = None) -> dict:
    levels_played = [{"name": level, "setup": level, "target": None, "target_label": "setup", "target_digest": None,
                      "max_cycles": 1000, "lost_min_pixels": 8, "wall_s": 1.0,
                      "per_episode": [_episode(EVAL_SEED_START + i, rates[(i + j) % len(rates)]) for i in
                                      range(episodes)]} for j, level in enumerate(levels)]
    tracker = {"spec": name, "name": name, "kind": "baseline", "action_type": "continuous", "digest": name,
               "config": {}}
    card = build_card(tracker, definition(episodes), levels_played, quick, [], {})
    if protocol:
        card["protocol"] = protocol
    return card


def _write(folder: Path, card: dict) -> Path:
    folder.mkdir(parents=True)
    (folder / "scorecard.json").write_text(json.dumps(card))
    return folder


@pytest.mark.fast
def test_cards_of_another_protocol_other_seeds_or_quick_are_not_compared(tmp_path, capsys, few_bootstrap_reps):
    good, bad = _card("good", [0.9, 1.0, 0.95]), _card("bad", [0.1, 0.3, 0.2])
    assert good["aggregates"]["iqm"] > bad["aggregates"]["iqm"]
    cases = {"quick": (_card("q", [0.5], episodes=QUICK_EPISODES, quick=True), "--quick score card"),
             "protocol": (_card("old", [0.5], protocol="v0"), "protocol 'v0', not 'v1'"),
             "seeds": (_card("more", [0.5], episodes=6), "other seeds (1000000-1000005 vs 1000000-1000003)"),
             "levels": (_card("lv", [0.5], levels=("setup1", "obstacles")), "other levels")}
    a = _write(tmp_path / "good", good)
    for name, (card, message) in cases.items():
        with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
            check_comparable([("good", good), (name, card)] if name in ("seeds", "levels") else [(name, card),
                                                                                                  ("good", good)])
        b = _write(tmp_path / name, card)
        with pytest.raises(SystemExit) as exit_:
            main(["compare", str(a), str(b)])
        lines = capsys.readouterr().err.strip().splitlines()
        assert exit_.value.code == 2 and len(lines) == 1 and "error: " in lines[0], lines
    out = tmp_path / "cmp.json"
    assert main(["compare", str(a), str(_write(tmp_path / "bad", bad)), "--out", str(out), "--quiet"]) == 0
    result = json.loads(out.read_text())
    assert result["probability_of_improvement"] == 1.0 and result["protocol"] == "v1"
    assert 0.0 <= result["probability_of_improvement_ci95"][0] <= 1.0
    for broken, message in ((tmp_path / "none", "no score card here"), (tmp_path / "cmp.json", "not a score card")):
        with pytest.raises(SystemExit):
            main(["compare", str(a), str(broken)])
        assert message in capsys.readouterr().err


@pytest.mark.fast
def test_leaderboard_ranks_comparable_cards_and_refuses_a_quick_one(tmp_path, few_bootstrap_reps):
    cards = [("bad.json", _card("bad", [0.1, 0.3, 0.2])), ("good.json", _card("good", [0.9, 1.0, 0.95]))]
    cards[1][1]["tracker"]["name"] = "good (continuous)"  # as a baseline's card names it
    cards[0][1]["tracker"]["spec"] = "/home/me/trackers/bad"  # as a shipped tracker's card gives its folder
    out = tmp_path / "docs" / "leaderboard.md"
    text = leaderboard(cards, out, expected=("good", "kcf", "bad", "csrt"), command="scripts/leaderboard.sh")
    rows = [line for line in text.splitlines() if line.startswith("| 1 ") or line.startswith("| 2 ")]
    assert rows[0].startswith("| 1 | good (continuous) |") and rows[1].startswith("| 2 | bad |")
    assert "Not scored yet at the full protocol: `kcf`, `csrt`." in text and "Made by `scripts/leaderboard.sh`" in text
    assert out.read_text() == text
    for png in ("leaderboard_aggregates.png", "leaderboard_profile.png"):
        assert (out.parent / png).read_bytes()[:4] == b"\x89PNG" and f"]({png})" in text
    # equal IQMs (the middle half of both is all 1.0): the better mean ranks first
    tied = [("low.json", _card("low", [1.0, 1.0, 1.0, 0.0])), ("high.json", _card("high", [1.0, 1.0, 1.0, 0.6]))]
    assert [c["aggregates"]["iqm"] for _, c in tied] == [1.0, 1.0]
    tied_rows = [line for line in leaderboard(tied, tmp_path / "tied.md").splitlines() if line.startswith("| 1 ")]
    assert tied_rows[0].startswith("| 1 | high |")
    with pytest.raises(ConfigError, match="--quick"):
        leaderboard([*cards, ("q.json", _card("q", [0.5], quick=True))], tmp_path / "other.md")
    assert not (tmp_path / "other.md").exists()


def test_a_module_class_tracker_gets_a_score_card(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))  # examples/ is importable from the checkout's root
    out = tmp_path / "card"
    card = run_benchmark(EXAMPLE, out, quick=True, progress=False, only_levels=["setup1"],
                         env_overrides={"max_cycles": 40})
    assert card["protocol"] == "v1" and card["quick"] is True and len(card["deviations"]) == 2
    assert card["tracker"]["kind"] == "class" and card["tracker"]["action_type"] == "continuous"
    assert card["tracker"]["digest"].startswith("sha256:")
    (level,) = card["levels"]
    assert [e["seed"] for e in level["per_episode"]] == [EVAL_SEED_START + i for i in range(QUICK_EPISODES)]
    assert level["max_cycles"] == 40 and level["metrics"]["episodes"] == QUICK_EPISODES
    assert 0.0 <= card["aggregates"]["iqm"] <= 1.0
    assert load_card(out)[1]["seeds"] == card["seeds"]
    assert "(--quick: development only" in (out / "scorecard.md").read_text()
    assert (out / "performance_profile.png").is_file() and (out / "aggregates.png").is_file()
    with pytest.raises(ConfigError, match="--quick score card"):
        check_comparable([load_card(out), load_card(out)])
    again = run_benchmark(EXAMPLE, out, quick=True, progress=False, only_levels=["setup1"],
                          env_overrides={"max_cycles": 40})  # the level is kept, not played again
    assert again["levels"][0]["per_episode"] == level["per_episode"]


def test_a_card_names_shipped_trackers_and_targets_by_their_path_in_the_home(tmp_path, monkeypatch):
    commits = iter(f"commit{i}" for i in range(10))  # HEAD moves on each call, as with commits during a run
    monkeypatch.setattr("eval.benchmark.git_commit", lambda: next(commits))
    out = tmp_path / "card"
    card = run_benchmark("setup1_discrete_td", out, quick=True, progress=False,
                         only_levels=["setup1", "crowd_adversary"], env_overrides={"max_cycles": 20})
    assert [level["played"]["git_commit"] for level in card["levels"]] == ["commit0", "commit0"]
    assert card["environment"]["git_commit"] == "commit1"  # where the card was assembled
    assert card["tracker"]["spec"] == "trackers/setup1_discrete_td" and card["tracker"]["kind"] == "learned"
    assert card["levels"][1]["target"] == "targets/crowd_adversary"
    kept = json.loads((out / "levels" / "crowd_adversary.json").read_text())
    assert kept["key"]["level"]["target"] == "targets/crowd_adversary"
    played = card["levels"][1]["played"]  # where the level was played, whoever assembles the card later
    assert played["processes"] == 1 and played["inference"]["actor_dtype"] == "float64"
    assert str(ROOT) not in (out / "scorecard.json").read_text() + (out / "scorecard.md").read_text()


class _Rammer:
    """Full speed ahead, into the target 0.2 m in front."""

    uses_info = False

    def reset(self, seed=None) -> None:
        pass

    def act(self, observation):
        return np.ones(2, np.float32)


def test_contacts_with_the_target_count_as_a_collision(closing):
    runner = closing(BenchmarkRunner("random", "setup1", "continuous", {"max_cycles": 60, "lost_min_pixels": 0}, None))
    runner.policy = _Rammer()
    episode = runner.play(EVAL_SEED_START)
    assert episode["collided"] and episode["collided_with"] == ["robot"] and episode["collision_steps"] > 0
    assert episode["steps"] == 60 and 0.0 <= episode["tracking_rate"] <= 1.0


def test_a_corrupt_model_inside_a_complete_zip_is_one_line_status_2(tmp_path, capsys):
    bad = tmp_path / "bad"
    bad.mkdir()
    shutil.copyfile(SHIPPED / "config.json", bad / "config.json")
    with zipfile.ZipFile(bad / "model.zip", "w") as z:
        z.writestr("data", "not a model")
    assert describe_tracker(str(bad)).kind == "learned"  # the zip is complete: it fails at its load
    with pytest.raises(SystemExit) as exit_:
        main(["benchmark", "--tracker", str(bad), "--quick", "--out", str(tmp_path / "res")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2 and len(lines) == 1 and "is not a readable tracker checkpoint" in lines[0], lines
    assert not (tmp_path / "res").exists()


BAD_TRACKERS = {
    "missing": (["--tracker", "runs/missing"], "neither a baseline"),
    "truncated": (["--tracker", "corrupt"], "is not a readable"),
    "unknown class": (["--tracker", "no_such_module:Tracker"], "cannot import Tracker"),
    "no action_type": (["--tracker", "tests.still_target:StillTarget"], "its action_type attribute must be"),
    "quick and episodes": (["--tracker", "random", "--episodes", "5"], "takes no --episodes"),
}


@pytest.mark.parametrize("case", list(BAD_TRACKERS))
def test_a_missing_or_corrupt_tracker_is_one_line_status_2(case, tmp_path, capsys, monkeypatch):
    argv, message = BAD_TRACKERS[case]
    monkeypatch.syspath_prepend(str(ROOT))
    (tmp_path / "corrupt").mkdir()
    shutil.copyfile(SHIPPED / "config.json", tmp_path / "corrupt" / "config.json")
    (tmp_path / "corrupt" / "model.zip").write_bytes((SHIPPED / "model.zip").read_bytes()[:100_000])
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main(["benchmark", *argv, "--quick", "--out", "res"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2 and len(lines) == 1 and message in lines[0], lines
    assert not (tmp_path / "res").exists()


def test_the_console_script_is_the_benchmark_command(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        benchmark_main(["--tracker", "runs/missing", "--out", str(tmp_path / "res")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2 and len(lines) == 1 and "neither a baseline" in lines[0], lines
    assert not (tmp_path / "res").exists()


def test_the_command_line_reports_a_corrupt_tracker_in_one_line(tmp_path):
    (tmp_path / "corrupt").mkdir()
    shutil.copyfile(SHIPPED / "config.json", tmp_path / "corrupt" / "config.json")
    (tmp_path / "corrupt" / "model.zip").write_bytes((SHIPPED / "model.zip").read_bytes()[:100_000])
    env = {**os.environ, "PYTHONPATH": str(ROOT), HOME_ENV: str(ROOT)}
    done = subprocess.run([sys.executable, "-m", "eval", "benchmark", "--tracker", "corrupt", "--out", "res"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert lines[0].startswith("python -m eval: error: ") and "corrupt/model.zip is not a readable" in lines[0]
    assert not (tmp_path / "res").exists()


@pytest.mark.fast
def test_committed_cards_agree_with_the_committed_matrix_cells_they_share():
    """The benchmark plays the evaluation's episodes: where a committed matrix cell measured the
    same tracker (by digest), setup, target, seeds and episodes as a committed card's level,
    their steps, lost rate and distance error are the same numbers. Continuous learned trackers are
    left out: their committed cells can predate float64 inference (played with float32 actions),
    and such cells differ from today's episodes in the sixth digit of the distance
    (crowd_continuous_hint on crowd_test: 864.50 steps in the cell, 864.53 in its card)."""
    cells = []
    for path in sorted((ROOT / "results").rglob("matrix.json")):
        data = json.loads(path.read_text())
        if (data["episodes"], data["seed_start"]) == (EPISODES, EVAL_SEED_START):
            cells += [cell for cell in data["cells"] if int(cell["episodes"]) == EPISODES]
    pairs = 0
    for path in sorted((ROOT / "results" / "benchmark").glob("*/scorecard.json")):
        card = json.loads(path.read_text())
        if card["tracker"]["kind"] != "baseline" and card["tracker"]["action_type"] == "continuous":
            continue
        digest = card["tracker"]["digest"]
        tracker = (digest[len("sha256:"):][:16] if digest.startswith("sha256:") else digest,
                   card["tracker"]["action_type"])
        for level in card["levels"]:
            for cell in cells:
                if ((cell.get("model_digest") or cell["tracker"], cell["action_type"]) != tracker
                        or (cell["setup"], cell["target"]) != (level["setup"], level["target_label"])):
                    continue
                pairs += 1
                for name in ("steps_per_episode", "lost_rate", "distance_error_m"):
                    assert level["metrics"][name] == pytest.approx(cell[name], abs=1e-9), (path, level["name"], name)
    assert pairs >= 50  # the committed cards share 50 (2026-12-24)

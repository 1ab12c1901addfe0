"""Behaviour cloning and DAgger of the privileged expert (train.imitation): the expert's
discrete labels, the beta schedule, the config's errors, and one short run on the real
simulator that writes a run folder evaluation loads, continues round by round, and learns."""

from __future__ import annotations

import csv
import itertools
import json

import numpy as np
import pytest
from gymnasium import spaces

from eval.runner import EVAL_SEED_START, EpisodeRunner
from pz_activetrack.config import EnvConfig
from pz_activetrack.envs.actions import discrete_levels
from pz_activetrack.exceptions import ConfigError, RunExistsError
from pz_activetrack.policies.controllers import PrivilegedTracker, wheel_fractions_to_action
from train.config import TrainConfig
from train.imitation import (
    ROUND_COLUMNS,
    ImitationConfig,
    build_learner,
    expert_label,
    fit,
    imitate,
    learner_actions,
    load_round_data,
    main,
    measure,
)
from train.ppo import TrackerPPO

IMAGE_SPACE = spaces.Box(0, 255, (64, 64, 3), np.uint8)
SHORT = {"max_cycles": 60}


def _rows(path) -> list[dict]:
    with open(path) as handle:
        return list(csv.DictReader(handle))


@pytest.mark.fast
def test_the_expert_label_is_the_discrete_pair_of_the_nearest_wheel_levels():
    config = EnvConfig(action_type="discrete")
    space = spaces.Discrete(config.wheel_speed_levels**2)
    grid = np.linspace(-1.0, 1.0, config.wheel_speed_levels)
    rng = np.random.default_rng(0)
    corners = list(itertools.product((-1.0, 0.0, 1.0), repeat=2))
    for left, right in [*corners, *rng.uniform(-1, 1, (200, 2)).tolist()]:
        index = wheel_fractions_to_action(config, left, right)
        decoded = discrete_levels(config, "tracker_0", space, index)
        nearest = (grid[np.abs(grid - left).argmin()], grid[np.abs(grid - right).argmin()])
        assert decoded == pytest.approx(nearest), (left, right, index)
    assert wheel_fractions_to_action(config, -1.0, -1.0) == 0
    assert wheel_fractions_to_action(config, 0.0, 0.0) == config.wheel_speed_levels**2 // 2
    assert wheel_fractions_to_action(config, 1.0, 1.0) == config.wheel_speed_levels**2 - 1
    # at the safe distance with the target to the left, the expert turns left on the spot
    label = expert_label(PrivilegedTracker(config), {"distance_m": config.safe_distance_m, "bearing_rad": 0.5})
    left, right = discrete_levels(config, "tracker_0", space, label)
    assert left < 0 < right and left == -right
    # and the label is the controller's own step, integrators included
    reference, labelled = PrivilegedTracker(config), PrivilegedTracker(config)
    for distance, bearing in [(0.5, 0.1), (0.45, 0.3), (0.3, -0.2)]:
        assert expert_label(labelled, {"distance_m": distance, "bearing_rad": bearing}) == \
            wheel_fractions_to_action(config, *reference.wheel_fractions(distance, bearing))


@pytest.mark.fast
def test_beta_schedule():
    assert [ImitationConfig().beta(i) for i in range(4)] == [1.0, 0.0, 0.0, 0.0]  # BC, then the learner alone
    assert [ImitationConfig(beta_decay=0.5).beta(i) for i in range(3)] == [1.0, 0.5, 0.25]
    assert [ImitationConfig(beta0=0.8, beta_decay=1.0).beta(i) for i in range(3)] == [0.8, 0.8, 0.8]


@pytest.mark.fast
@pytest.mark.parametrize(("fields", "message"), [
    ({"iterations": 0}, "iterations must be an int >= 1"),
    ({"steps_per_iteration": -5}, "steps_per_iteration must be an int >= 1"),
    ({"epochs": 0}, "epochs must be an int >= 1"),
    ({"batch_size": 0}, "batch_size must be an int >= 1"),
    ({"beta0": 1.5}, r"beta0 must be in \[0, 1\]"),
    ({"beta_decay": -0.1}, r"beta_decay must be in \[0, 1\]"),
    ({"lr": 0.0}, "lr must be > 0"),
    ({"lr": float("nan")}, "lr must be > 0"),
    ({"seed": 500_000}, "seed must be in the training seed range"),
    ({"seed": -1}, "seed must be in the training seed range"),
    ({"setup": "nowhere"}, "setup must be one of"),
    ({"setup": "teams_2v2"}, "team of trackers"),
    ({"expert_safe_distance_m": 0.0}, "expert_safe_distance_m must be None or > 0"),
])
def test_config_errors(fields, message):
    with pytest.raises(ConfigError, match=message):
        ImitationConfig(**fields)


@pytest.mark.fast
def test_command_line_errors_are_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--iterations", "0", "--out", str(tmp_path / "run")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("python -m train.imitation: error:") and "\n" not in err
    assert "iterations must be an int >= 1, got 0" in err
    with pytest.raises(SystemExit) as exit_info:
        main(["--init-from", str(tmp_path / "missing.zip"), "--out", str(tmp_path / "run")])
    assert exit_info.value.code == 2
    assert "--init-from" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


@pytest.mark.fast
def test_a_folder_of_another_run_is_refused_before_any_work(tmp_path):
    cfg = ImitationConfig(iterations=1, steps_per_iteration=10)
    (tmp_path / "ppo").mkdir()
    (tmp_path / "ppo" / "config.json").write_text(json.dumps({"train": {}}))
    with pytest.raises(RunExistsError, match="not an imitation run"):
        imitate(cfg, tmp_path / "ppo", progress=False)
    state = tmp_path / "other" / "imitation" / "state.json"
    state.parent.mkdir(parents=True)
    state.write_text(json.dumps({"config": {**cfg.to_dict(), "lr": 1e-3}, "rounds_done": 1}))
    with pytest.raises(RunExistsError, match=r"other settings \(lr: 0.001 -> 0.0003\)"):
        imitate(cfg, tmp_path / "other", progress=False)


@pytest.mark.fast
@pytest.mark.parametrize("action_type", ["discrete", "continuous"])
def test_the_learner_acts_as_the_policy_predicts(action_type):
    cfg = ImitationConfig(action_type=action_type, init_from=None)
    action_space = (spaces.Discrete(25) if action_type == "discrete" else spaces.Box(-1.0, 1.0, (2,), np.float32))
    model = build_learner(cfg, cfg.train_config(), IMAGE_SPACE, action_space)
    images = np.random.default_rng(1).integers(0, 256, (6, 64, 64, 3), dtype=np.uint8)
    predicted, _ = model.predict(images, deterministic=True)
    np.testing.assert_allclose(learner_actions(model.policy, images), predicted, rtol=1e-5, atol=1e-6)


def test_short_dagger_run_is_a_tracker_that_evaluation_loads_and_continues_round_by_round(tmp_path):
    run = tmp_path / "run"
    first = ImitationConfig(iterations=1, steps_per_iteration=120, epochs=1, env_overrides=SHORT)
    imitate(first, run, progress=False)
    rounds = _rows(run / "rounds.csv")
    assert [list(r) for r in rounds] == [list(ROUND_COLUMNS)]
    assert len(rounds) == 1 and rounds[0]["beta"] == "1.0" and float(rounds[0]["learner_share"]) == 0.0
    assert float(rounds[0]["lost_rate"]) == 0.0  # the expert keeps its target
    assert int(rounds[0]["env_steps"]) >= 120 and int(rounds[0]["env_steps"]) % 60 == 0  # whole episodes
    config = json.loads((run / "config.json").read_text())
    assert {"train", "env", "imitation", "result"} <= set(config)
    assert TrainConfig.load(run / "config.json").setup == "crowd_train"
    assert config["train"]["init_from"].endswith("setup1_discrete_td/model.zip")
    assert config["imitation"]["env_steps"] == config["result"]["timesteps"] == int(rounds[0]["env_steps"])
    round0 = load_round_data(run / "imitation" / "round_000.npz")

    # the same command with another round continues the run: round 0 is kept, round 1 is the learner's
    second = ImitationConfig(iterations=2, steps_per_iteration=120, epochs=1, env_overrides=SHORT)
    imitate(second, run, progress=False)
    rounds2 = _rows(run / "rounds.csv")
    assert len(rounds2) == 2 and rounds2[0] == rounds[0]
    assert rounds2[1]["beta"] == "0.0" and float(rounds2[1]["learner_share"]) == 1.0
    assert int(rounds2[1]["env_steps"]) > int(rounds[0]["env_steps"])
    assert int(rounds2[1]["samples"]) == int(rounds2[1]["env_steps"])
    for kept, now in zip(round0, load_round_data(run / "imitation" / "round_000.npz"), strict=True):
        np.testing.assert_array_equal(kept, now)
    assert sorted(p.name for p in (run / "imitation").glob("*.zip")) == ["round_001.zip"]
    episodes = _rows(run / "episodes.csv")
    assert [int(e["episode"]) for e in episodes] == list(range(1, len(episodes) + 1))
    assert sum(int(e["length"]) for e in episodes) == int(rounds2[1]["env_steps"])
    imitate(second, run, progress=False)  # nothing left to do
    assert len(_rows(run / "rounds.csv")) == 2

    # evaluation plays it as any tracker
    runner = EpisodeRunner(str(run), "crowd_train", env_overrides=SHORT)
    try:
        result = runner.run(EVAL_SEED_START)
    finally:
        runner.close()
    assert 1 <= result["steps"] <= 60

    # training lowers the imitation loss on a fixed batch: the run's aggregate
    images, labels = (np.concatenate(parts) for parts in zip(
        round0, load_round_data(run / "imitation" / "round_001.npz"), strict=True))
    model = TrackerPPO.load(run / "model.zip", device="cpu")
    before, _ = measure(model.policy, images, labels)
    fit(model.policy, images, labels, epochs=5, batch_size=64, rng=np.random.default_rng(0))
    after, agreement = measure(model.policy, images, labels)
    assert after < 0.8 * before, (before, after)
    assert 0.0 <= agreement <= 1.0


def test_the_expert_can_follow_closer_against_another_target(tmp_path):
    """With a target of its own (the crowd adversary: its scan and speed limit applied) and
    the expert at 0.12 m, the expert's episodes end nearer than the env's 0.2 m, and the run
    records both choices while the env keeps its own safe distance."""
    run = tmp_path / "run"
    cfg = ImitationConfig(iterations=1, steps_per_iteration=150, epochs=1, target="crowd_adversary",
                          expert_safe_distance_m=0.12, env_overrides={"max_cycles": 150})
    imitate(cfg, run, progress=False)
    config = json.loads((run / "config.json").read_text())
    assert config["train"]["target"].endswith("crowd_adversary")
    assert config["imitation"]["config"]["expert_safe_distance_m"] == 0.12
    assert config["env"]["safe_distance_m"] == EnvConfig().safe_distance_m
    episodes = _rows(run / "episodes.csv")
    assert float(episodes[0]["mean_distance_error_m"]) > 0.03  # held near 0.12 m, not at 0.2 m

"""Learned and adversarial targets: the target's reward, the alternating loop, the matrix."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import pz_activetrack
from pz_activetrack.config import TargetRewardConfig
from pz_activetrack.envs.rewards import target_reward

SHAPED = TargetRewardConfig(zero_sum_with="negative", tracked_step_penalty=0.0, lost_bonus=1.0,
                            far_penalty_per_m=0.01, near_distance_m=0.6,
                            region_penalty_per_m=0.02, region_radius_m=1.0)


@pytest.mark.fast
def test_target_reward_by_hand():
    plain = TargetRewardConfig()
    # zero-sum with the tracker's own reward by default, no shaping
    assert target_reward(plain, -1.0, 0.3, 0.05, 0.1, lost=True, distance_m=2.0, offset_from_start_m=5.0) == -0.3
    # dense zero-sum: the target earns the tracker's errors e_d + e_a
    assert target_reward(SHAPED, -1.0, 0.3, 0.05, 0.1, False, 0.25, 0.5) == pytest.approx(0.15)
    # lost nearby: + bonus; lost by distance (beyond near_distance_m): no bonus, a penalty per metre
    assert target_reward(SHAPED, -1.0, 0.3, 0.05, 0.1, True, 0.4, 0.5) == pytest.approx(1.15)
    assert target_reward(SHAPED, -1.0, 0.3, 0.05, 0.1, True, 1.6, 0.5) == pytest.approx(0.15 - 0.01 * 1.0)
    # 1.5 m from its start: 0.5 m beyond the region
    assert target_reward(SHAPED, -1.0, 0.3, 0.05, 0.1, False, 0.25, 1.5) == pytest.approx(0.15 - 0.02 * 0.5)
    # each tracked step costs the target; a loss by distance costs it every step left
    taxed = TargetRewardConfig(zero_sum_with="negative", tracked_step_penalty=0.5, lost_bonus=1.0)
    assert target_reward(taxed, -1.0, 0.0, 0.05, 0.1, False, 0.25, 0.0, steps_left=600) == pytest.approx(-0.35)
    assert target_reward(taxed, -1.0, 0.0, 0.05, 0.1, True, 0.25, 0.0, steps_left=600) == pytest.approx(0.65)
    assert target_reward(taxed, -1.0, 0.0, 0.05, 0.1, True, 0.9, 0.0, steps_left=600) == pytest.approx(
        0.15 - 0.5 - 0.5 * 600)
    with pytest.raises(ValueError, match="zero_sum_with"):
        TargetRewardConfig(zero_sum_with="tracker_reward")
    with pytest.raises(ValueError, match="lost_bonus"):
        TargetRewardConfig(lost_bonus=-1.0)


def test_env_applies_the_target_speed_limit_and_shaping(closing):
    env = closing(pz_activetrack.parallel_env(action_type="continuous", target_max_wheel_fraction=0.6,
                                      target_reward=SHAPED.__dict__))
    space = env.action_space("target_0")
    assert float(space.high[0]) == pytest.approx(0.6) and float(space.low[1]) == pytest.approx(-0.6)
    env.reset(seed=3)
    start = env.unwrapped._world.robots["target_0"].pose2d()[:2]
    for _ in range(20):
        _, rewards, _, _, infos = env.step({"tracker_0": np.zeros(2, np.float32),
                                            "target_0": np.array([0.6, 0.6], np.float32)})
    info = infos["target_0"]
    x, y = env.unwrapped._world.robots["target_0"].pose2d()[:2]
    expected = target_reward(SHAPED, -1.0, rewards["tracker_0"], info["distance_error"], info["angle_error"],
                             False, info["distance_m"], math.hypot(x - start[0], y - start[1]))
    assert rewards["target_0"] == pytest.approx(expected)
    assert rewards["target_0"] == pytest.approx(info["distance_error"] + info["angle_error"])  # near, in region
    with pytest.raises(pz_activetrack.InvalidActionError, match=r"outside Box\(-0.6, 0.6\)"):
        env.step({"tracker_0": np.zeros(2, np.float32), "target_0": np.array([0.7, 0.0], np.float32)})
    with pytest.raises(ValueError, match="target_max_wheel_fraction"):
        pz_activetrack.parallel_env(target_max_wheel_fraction=1.5)


@pytest.fixture(scope="module")
def tiny_tracker(tmp_path_factory):
    from train.config import TrainConfig
    from train.run import train

    run = tmp_path_factory.mktemp("tracker") / "tiny_discrete_td"
    train(TrainConfig(n_steps=32, batch_size=32, n_epochs=1, timesteps=32), run, progress=False)
    return run


@pytest.fixture(scope="module")
def two_rounds(tiny_tracker, tmp_path_factory):
    from experiments.adversary import AdversaryConfig, run_rounds

    out = tmp_path_factory.mktemp("adversary")
    cfg = AdversaryConfig(tracker=str(tiny_tracker), rounds=2, target_timesteps=64, tracker_timesteps=32,
                          target_n_steps=64, target_batch_size=32, target_n_epochs=1, checkpoint_every_steps=10**6)
    return cfg, out, run_rounds(cfg, out, progress=False)


def test_alternating_rounds_save_and_reload_both_sides(two_rounds, tiny_tracker):
    from eval.runner import evaluate
    from pz_activetrack.policies.sb3 import SB3Policy
    from train.ppo import TrackerPPO

    cfg, out, result = two_rounds
    assert [r["round"] for r in result["rounds"]] == [1, 2]
    assert json.loads((out / "rounds.json").read_text()) == result
    for r in (1, 2):
        target = json.loads((out / f"round_{r}" / "target" / "config.json").read_text())
        assert target["target_env"]["target_max_wheel_fraction"] == pytest.approx(0.6)
        assert target["target_env"]["target_reward"]["lost_bonus"] == cfg.lost_bonus
        assert target["tracker"] == (str(tiny_tracker) if r == 1 else str(out / "round_1" / "tracker"))
        tracker = json.loads((out / f"round_{r}" / "tracker" / "config.json").read_text())["train"]
        # a tracker plays the newest target and every one before it, then the scripted ones
        rounds_targets = ",".join(str(out / f"round_{k}" / "target" / "model.zip") for k in range(1, r + 1))
        assert tracker["target"] == f"mix:{rounds_targets},{','.join(cfg.scripted_mix)}"
        assert tracker["init_from"].endswith("model.zip")
        assert tracker["env_overrides"]["target_max_wheel_fraction"] == pytest.approx(0.6)
    # round 2's target went on from round 1's, so it has seen both rounds' steps
    assert SB3Policy(out / "round_2" / "target" / "model.zip").model.num_timesteps == 128
    target = SB3Policy(out / "round_2" / "target" / "model.zip")
    action = target.act(np.zeros(15, np.float32))
    assert action.shape == (2,) and np.abs(action).max() <= 0.6 + 1e-6
    TrackerPPO.load(out / "round_2" / "tracker" / "model.zip")
    # the learned target plays in evaluation, in its own speed limit
    result = evaluate(str(out / "round_2" / "tracker"), "setup1", episodes=2,
                      target=str(out / "round_2" / "target"), env_overrides={"max_cycles": 20})
    assert result["target"] == "target" and all(1 <= e["steps"] <= 20 for e in result["per_episode"])


def test_finished_rounds_are_not_redone(two_rounds, monkeypatch):
    import experiments.adversary as adversary

    cfg, out, result = two_rounds
    monkeypatch.setattr(adversary, "train_target", lambda *a, **k: pytest.fail("round trained again"))
    assert adversary.run_rounds(cfg, out, progress=False) == result


@pytest.mark.fast
def test_hardening_from_a_missing_tracker_is_a_clear_error(tmp_path):
    from experiments.adversary import AdversaryConfig, run_rounds

    with pytest.raises(FileNotFoundError, match="config.json"):
        run_rounds(AdversaryConfig(tracker=str(tmp_path / "none"), target_timesteps=8), tmp_path / "out",
                   progress=False)


def test_matrix_has_one_cell_per_tracker_and_target(two_rounds, tiny_tracker, tmp_path):
    from eval.matrix import build_matrix

    _, out, _ = two_rounds
    adversary = str(out / "round_1" / "target" / "model.zip")
    trackers = [str(tiny_tracker), "privileged"]
    targets = ["setup1", "obstacles", adversary]
    cells = build_matrix(trackers, targets, episodes=1, env_overrides={"max_cycles": 6}, out=tmp_path,
                         progress=False)
    assert [(c["tracker"], c["column"]) for c in cells] == [
        (t if t == "privileged" else "tiny_discrete_td", c) for t in trackers for c in targets]
    assert {c["setup"] for c in cells if c["column"] == adversary} == {"setup1"}
    markdown = (tmp_path / "matrix.md").read_text()
    assert markdown.count("\n| ") == 1 + len(trackers)  # header + one line per tracker
    assert "target (in setup1)" in markdown
    assert len(json.loads((tmp_path / "matrix.json").read_text())["cells"]) == 6
    # cells are reused from earlier results with the same settings (no env overrides)
    first = build_matrix(["privileged"], ["setup1"], episodes=1, out=tmp_path / "a", progress=False)
    again = build_matrix(["privileged"], ["setup1"], episodes=1, reuse=[tmp_path / "a" / "matrix.json"],
                         progress=False)
    assert again[0]["reused"] and not first[0]["reused"]
    assert again[0]["distance_error_m"] == first[0]["distance_error_m"]
    # compute=False: the table of the cells found so far, nothing evaluated, the missing ones "-"
    partial = build_matrix(["privileged", "passive"], ["setup1", "setup2"], episodes=1,
                           reuse=[tmp_path / "a" / "matrix.json"], out=tmp_path / "b", progress=False, compute=False)
    assert [(c["tracker"], c["column"], c["reused"]) for c in partial] == [("privileged", "setup1", True)]
    table = (tmp_path / "b" / "matrix.md").read_text()
    assert "| tracker | setup1 | setup2 |" in table and "| passive (discrete) | - | - |" in table
    assert f"| privileged (discrete) | {first[0]['steps_per_episode']:.0f} / " in table and table.count(" | - |") == 2

"""Baseline trackers: the passive (colour-segmentation) pipeline's estimates and
tracking, the visual trackers' (OpenCV CSRT/KCF) first-frame start, estimates and
tracking, the random tracker's seeding, the privileged baseline's interface."""

from __future__ import annotations

import sys
import types

import pytest

import pz_activetrack
from eval.baselines import OPENCV_PACKAGE, PassiveTracker, PrivilegedBaseline, RandomTracker, VisualTracker
from eval.runner import evaluate
from pz_activetrack.envs import setups
from pz_activetrack.sim.world import TrackingWorld


@pytest.mark.parametrize("x, y", [(0.2, 0.0), (0.3, 0.05), (0.25, -0.06), (0.5, 0.1), (0.15, 0.0)])
def test_passive_estimates_distance_and_bearing_from_the_image(x, y, closing):
    env = closing(pz_activetrack.parallel_env())
    env.reset(seed=0)
    world = env._world
    world.robots["tracker_0"].place(0.0, 0.0, 0.0)
    world.robots["target_0"].place(x, y, 0.3)
    image, _ = world.tracker_view()
    truth = world.evaluate()
    distance, bearing = PassiveTracker(env.config).estimate(image)
    assert distance == pytest.approx(truth.distance_m, rel=0.07)
    assert bearing == pytest.approx(truth.bearing_rad, abs=0.02)


def test_passive_sees_nothing_when_the_target_is_behind(closing):
    env = closing(pz_activetrack.parallel_env())
    env.reset(seed=0)
    env._world.robots["tracker_0"].place(0.0, 0.0, 0.0)
    env._world.robots["target_0"].place(-0.3, 0.0, 0.0)
    image, _ = env._world.tracker_view()
    tracker = PassiveTracker(env.config)
    assert tracker.estimate(image) is None
    assert tracker.act(image) == 1 * 5 + 3  # searching: turn left in place (wheels -max/2, +max/2)
    left, right = PassiveTracker(pz_activetrack.EnvConfig(action_type="continuous")).act(image)
    assert left == -right != 0


def test_passive_tracker_keeps_a_setup1_target_for_a_whole_episode(closing):
    env = closing(setups.make_env("setup1"))
    tracker = PassiveTracker(env.unwrapped.config)
    obs, _ = env.reset(seed=0)
    tracker.reset(0)
    steps = 0
    while env.agents:
        obs, _, _, _, infos = env.step({"tracker_0": tracker.act(obs["tracker_0"])})
        steps += 1
    assert steps == 1000


def test_random_tracker_is_seeded_and_privileged_uses_info(closing):
    env = closing(pz_activetrack.parallel_env())
    a, b = RandomTracker(env.action_space("tracker_0")), RandomTracker(env.action_space("tracker_0"))
    a.reset(5)
    first = [a.act(None) for _ in range(20)]
    b.reset(5)
    assert [b.act(None) for _ in range(20)] == first
    privileged = PrivilegedBaseline(env.config)
    assert privileged.uses_info and not PassiveTracker.uses_info
    _, infos = env.reset(seed=0)
    action = privileged.act(None, infos["tracker_0"])
    assert 0 <= action < env.action_space("tracker_0").n


def _placed_view(env, x, y):
    world = env._world
    world.robots["tracker_0"].place(0.0, 0.0, 0.0)
    world.robots["target_0"].place(x, y, 0.3)
    image, _ = world.tracker_view()
    return image, world.target_bbox_px(), world.evaluate()


@pytest.mark.parametrize("algorithm", ["csrt", "kcf"])
@pytest.mark.parametrize("x, y", [(0.2, 0.0), (0.3, 0.05), (0.25, -0.06), (0.5, 0.1)])
def test_visual_tracker_estimates_distance_and_bearing_from_its_box(algorithm, x, y, closing):
    env = closing(pz_activetrack.parallel_env())
    env.reset(seed=0)
    image, bbox, truth = _placed_view(env, x, y)
    tracker = VisualTracker(env.config, algorithm)
    tracker.reset(0)
    tracker.start(image, bbox)
    assert tracker.track(image) == bbox  # the first image is the start box's own
    # Then the OpenCV tracker itself, on the upscaled image, its box mapped back to pixels.
    # The ground-truth box spans the wheels and is rounded out to whole pixels: up to 8 %
    # short here, where the passive pipeline's red body is within 5 %.
    distance, bearing = tracker.estimate(image)
    assert distance == pytest.approx(truth.distance_m, rel=0.1)
    assert bearing == pytest.approx(truth.bearing_rad, abs=0.03)


def test_visual_tracker_without_a_first_box_searches(closing):
    env = closing(pz_activetrack.parallel_env())
    env.reset(seed=0)
    image, _, _ = _placed_view(env, 0.2, 0.0)
    tracker = VisualTracker(env.config)
    tracker.reset(0)
    tracker.start(image, None)  # the runner's call when the target is not visible at reset
    assert tracker.estimate(image) is None
    assert tracker.act(image) == 1 * 5 + 3  # searching as the passive pipeline does: turn left in place


@pytest.fixture
def box_reads(monkeypatch):
    """Counts the reads of the ground-truth box, wherever a tracker would take it from."""
    reads = []
    truth = TrackingWorld.target_bbox_px

    def counted(world):
        reads.append(world)
        return truth(world)

    monkeypatch.setattr(TrackingWorld, "target_bbox_px", counted)
    return reads


@pytest.mark.slow
def test_csrt_tracks_a_setup1_target_from_the_first_frame_box_alone(box_reads):
    result = evaluate("csrt", "setup1", episodes=3, env_overrides={"max_cycles": 300})
    # Measured on these seeds (CSRT, 2x): 300, 300 and 152 steps, distance errors 0.063,
    # 0.031 and 0.087 m; the passive pipeline keeps all three within 0.007 m. CSRT's box
    # hardly changes scale: when the target comes closer its box stays narrow, the
    # distance estimate too far, and the tracker closes in until the robots touch (the
    # third episode is lost from there). The thresholds leave room for that, not for a
    # tracker that drifts off early or never holds the safe distance.
    steps = sorted(e["steps"] for e in result["per_episode"])
    assert steps[1:] == [300, 300] and steps[0] >= 100
    assert result["distance_error_m"] < 0.1
    assert min(e["distance_error_m"] for e in result["per_episode"]) < 0.05
    assert len(box_reads) == 3  # once per episode: at the start, never after


def test_kcf_runs_through_the_runner_and_reads_the_box_once_per_episode(box_reads):
    result = evaluate("kcf", "setup1", episodes=2, env_overrides={"max_cycles": 20})
    assert all(1 <= e["steps"] <= 20 for e in result["per_episode"])
    assert len(box_reads) == 2


@pytest.mark.fast
def test_visual_tracker_without_opencv_contrib_is_a_clear_error(monkeypatch):
    config = pz_activetrack.EnvConfig()
    monkeypatch.setitem(sys.modules, "cv2", None)  # import cv2 raises ImportError
    with pytest.raises(ImportError, match=f"pip install {OPENCV_PACKAGE}"):
        VisualTracker(config)
    plain = types.ModuleType("cv2")  # opencv-python without the contrib modules
    plain.__version__, plain.__file__ = "5.1.0", "site-packages/cv2/__init__.py"
    monkeypatch.setitem(sys.modules, "cv2", plain)
    with pytest.raises(ImportError, match=f"lacks the contrib trackers.*pip install {OPENCV_PACKAGE}"):
        VisualTracker(config)
    with pytest.raises(ValueError, match="algorithm"):
        VisualTracker(config, "mosse")

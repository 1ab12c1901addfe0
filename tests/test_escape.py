"""The evasive target (scripted_targets.ObstacleHugger), the parametrised-target folders that
ship it, and the search that tunes it (experiments.escape_search): the scripted targets'
rules, clear errors, resumable search results."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from eval.runner import EpisodeRunner
from experiments import escape_search
from pz_activetrack.exceptions import ConfigError, RunNotFoundError
from pz_activetrack.policies.targets import make_target, target_env_kwargs, target_label
from pz_activetrack.tools import home
from scripted_targets import ObstacleHugger
from scripted_targets import observation as layout
from scripted_targets.escape import MAX_WHEEL_FRACTION, PARAM_BOUNDS, SCAN_RAYS, TARGET_ENV

OBS_SIZE = layout.target_observation_size(8, SCAN_RAYS)
SCAN = layout.scan_slice(8, SCAN_RAYS)


def _observation(tracker_xy=(-0.2, 0.0), rays: dict[int, tuple[float, float]] | None = None) -> np.ndarray:
    """A target observation with the tracker at ``tracker_xy`` and ray i at distance d (m) of
    a robot (flag 1) or an obstacle (flag 0): ``rays = {i: (d, flag)}``."""
    obs = np.zeros(OBS_SIZE, np.float32)
    obs[layout.TRACKER_XY] = tracker_xy
    scan = obs[SCAN].reshape(SCAN_RAYS, 2)
    for i, (distance, robot) in (rays or {}).items():
        scan[i] = (1.0 - distance, robot)  # scan range 1 m
    obs[SCAN] = scan.ravel()
    return obs


@pytest.mark.fast
def test_every_action_keeps_the_scripted_targets_speed_limit():
    rng = np.random.default_rng(0)
    policies = [ObstacleHugger(), ObstacleHugger(side=-1.0, hug_gain=20.0, heading_gain=4.0)]
    for _ in range(500):
        obs = rng.uniform(0.0, 1.0, OBS_SIZE).astype(np.float32)
        obs[SCAN][1::2] = rng.integers(0, 2, SCAN_RAYS)
        obs[layout.TRACKER_XY] = rng.uniform(-1.0, 1.0, 2)
        for policy in policies:
            action = policy.act(obs)
            assert action.dtype == np.float32 and action.shape == (2,)
            assert np.all(np.abs(action) <= MAX_WHEEL_FRACTION + 1e-7)


@pytest.mark.fast
def test_it_turns_in_place_before_anything_ahead_robot_or_obstacle():
    for robot in (0.0, 1.0):
        left, right = ObstacleHugger(side=1.0).act(_observation(rays={0: (0.03, robot)}))
        assert left == pytest.approx(-right) and left > 0  # hugging on the left: turns right, no push
        left, right = ObstacleHugger(side=-1.0).act(_observation(rays={0: (0.03, robot)}))
        assert left == pytest.approx(-right) and left < 0


@pytest.mark.fast
def test_it_holds_the_hugged_obstacle_at_its_distance():
    policy = ObstacleHugger(side=1.0, hug_m=0.05)
    left_ray = SCAN_RAYS // 4  # 90 degrees to the left
    too_far = policy.act(_observation(rays={left_ray: (0.15, 0.0)}))
    too_near = policy.act(_observation(rays={left_ray: (0.02, 0.0)}))
    at = policy.act(_observation(rays={left_ray: (0.05, 0.0)}))
    assert too_far[1] > too_far[0]  # turns left, towards it
    assert too_near[0] > too_near[1]  # turns right, away
    assert at[0] == pytest.approx(at[1]) == pytest.approx(0.6)
    # a robot on that side is not an obstacle to hug: with nothing else in range, it flees
    # the tracker behind it, i.e. drives on ahead
    flee = policy.act(_observation(rays={left_ray: (0.05, 1.0)}))
    assert flee[0] == pytest.approx(flee[1])


@pytest.mark.fast
def test_it_seeks_the_obstacle_away_from_the_tracker():
    ahead_left, behind = 2, 9  # 45 degrees left; 202.5 degrees, behind on the right
    policy = ObstacleHugger(side=1.0, seek_offset_rad=0.0, away_weight=3.0)
    left, right = policy.act(_observation(tracker_xy=(-0.2, 0.0), rays={ahead_left: (0.6, 0.0), behind: (0.6, 0.0)}))
    assert right > left  # towards the one ahead, away from the tracker


@pytest.mark.fast
def test_bad_parameters_and_observations_are_clear_errors():
    with pytest.raises(ValueError, match="unknown ObstacleHugger parameters"):
        ObstacleHugger(speeed=0.5)
    with pytest.raises(ValueError, match="16-ray scan"):
        ObstacleHugger().act(np.zeros(15, np.float32))
    assert set(PARAM_BOUNDS) == set(ObstacleHugger().params.__dataclass_fields__)


@pytest.mark.fast
def test_its_name_brings_the_env_settings_it_needs():
    assert isinstance(make_target("obstacle_hugger"), ObstacleHugger)
    assert target_env_kwargs("obstacle_hugger") == TARGET_ENV
    assert target_env_kwargs("scripted_targets.escape:ObstacleHugger") == TARGET_ENV
    assert target_env_kwargs("constant") == {}


def _write(folder, config) -> str:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "config.json").write_text(json.dumps(config))
    return str(folder)


@pytest.mark.fast
def test_a_parametrised_target_folder_builds_its_policy(tmp_path):
    spec = _write(tmp_path / "hugger", {"policy": escape_search.POLICY, "params": {"side": -1.0, "speed": 0.4},
                                        "target_env": TARGET_ENV})
    policy = make_target(spec)
    assert isinstance(policy, ObstacleHugger)
    assert policy.params.side == -1.0 and policy.params.speed == 0.4
    assert target_env_kwargs(spec) == TARGET_ENV
    assert target_label(spec) == "hugger"
    assert make_target(f"mix:{spec},constant").policies[0].params.speed == 0.4


@pytest.mark.fast
@pytest.mark.parametrize(("config", "message"), [
    ({"policy": "scripted_targets.escape:NoSuchClass"}, "cannot import"),
    ({"policy": "no_colon"}, "must be 'module:Class'"),
    ({"policy": escape_search.POLICY, "params": {"speeed": 1}}, "rejects its params"),
    ({"policy": "scripted_targets.observation:SCAN_VALUES_PER_RAY"}, "rejects its params|no reset"),
])
def test_a_bad_parametrised_target_is_a_config_error(tmp_path, config, message):
    with pytest.raises(ConfigError, match=message):
        make_target(_write(tmp_path / "bad", config))


@pytest.mark.fast
def test_shipped_parametrised_targets_resolve_by_name(tmp_path, monkeypatch):
    _write(tmp_path / "targets" / "hider", {"policy": escape_search.POLICY, "params": {}})
    monkeypatch.setattr(home, "targets_dir", lambda: tmp_path / "targets")
    assert home.resolve_target("hider") == str(tmp_path / "targets" / "hider")


@pytest.mark.fast
def test_search_parameters_map_to_the_box_and_back():
    unit = np.linspace(0.0, 1.0, len(PARAM_BOUNDS))
    params = escape_search.to_params(unit)
    for name, (low, high) in PARAM_BOUNDS.items():
        assert low <= params[name] <= high
    np.testing.assert_allclose(escape_search.to_unit(params), unit, atol=1e-5)
    assert escape_search.fitness(False, 10, 1000) == 0.0
    assert escape_search.fitness(True, 1000, 1000) == 1.0 < escape_search.fitness(True, 100, 1000)


def test_in_the_crowd_it_obeys_the_rules(closing):
    """In a crowd_train episode: every wheel within 0.6 of the limit, and it never drives into
    the tracker (its centre keeps more than two body radii away)."""
    runner = EpisodeRunner("privileged", "crowd_train", target="obstacle_hugger",
                           env_overrides={"max_cycles": 300})
    closing(runner.env)
    world = runner.env.unwrapped._world
    limit = MAX_WHEEL_FRACTION * runner.env.unwrapped.config.epuck.max_wheel_speed_rad_s
    radius = runner.env.unwrapped.config.epuck.body_radius_m
    wheels, gaps = [], []

    def on_step(env, observation, info):
        wheels.append(np.abs(world.robots["target_0"].wheel_speeds_rad_s).max())
        (tx, ty, _), (ax, ay, _) = world.pose("tracker_0"), world.pose("target_0")
        gaps.append(math.hypot(tx - ax, ty - ay))

    metrics = runner.run(7, on_step=on_step)
    assert metrics["steps"] > 20
    assert max(wheels) <= limit + 1e-6
    assert min(gaps) > 2 * radius


def test_the_search_writes_a_target_and_resumes(tmp_path):
    out = tmp_path / "search"
    base = {"tracker": "privileged", "setup": "obstacles", "population": 2, "elite": 1, "episodes": 1,
            "processes": 1, "out": out, "quiet": True}
    state = escape_search.search(escape_search.EscapeSearchCommand(generations=1, **base), progress=False)
    assert state["generation"] == 1 and state["env_steps"] > 0
    rows = list(csv.DictReader((out / "search.csv").open()))
    assert len(rows) == 2 and {r["generation"] for r in rows} == {"0"}
    target = json.loads((out / "target" / "config.json").read_text())
    assert target["policy"] == escape_search.POLICY and target["target_env"] == TARGET_ENV
    assert isinstance(make_target(str(out / "target")), ObstacleHugger)
    # a second call with more generations plays only the new one
    state = escape_search.search(escape_search.EscapeSearchCommand(generations=2, **base), progress=False)
    assert state["generation"] == 2 and len(state["curve"]) == 2
    assert [r["generation"] for r in csv.DictReader((out / "search.csv").open())] == ["0", "0", "1", "1"]
    with pytest.raises(ConfigError, match="other settings"):
        escape_search.search(escape_search.EscapeSearchCommand(generations=2, **{**base, "population": 3}),
                             progress=False)


def test_a_missing_tracker_is_an_error_before_the_search_starts(tmp_path):
    with pytest.raises(RunNotFoundError):
        escape_search.search(escape_search.EscapeSearchCommand(tracker=str(tmp_path / "none"), out=tmp_path / "o",
                                                               quiet=True), progress=False)
    assert not (tmp_path / "o").exists()


@pytest.mark.fast
def test_the_shipped_crowd_adversary_is_a_tuned_hugger_within_the_rules():
    spec = home.resolve_target("crowd_adversary")
    config = json.loads((home.targets_dir() / "crowd_adversary" / "config.json").read_text())
    policy = make_target(spec)
    assert isinstance(policy, ObstacleHugger)
    assert policy.params.__dict__ == pytest.approx(config["params"])
    assert target_env_kwargs(spec) == TARGET_ENV  # the scripted targets' speed limit, the scan
    assert config["setup"] == "crowd_train" and config["generations"] == len(config["curve"])

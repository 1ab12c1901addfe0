"""The public API, whatever the layout inside the package: the names a user imports from
``pz_activetrack``, the setups by name as ``pz_activetrack.setups``, the registry ids and
the Gymnasium entry point. The library's internal modules have no old names to fall back
on (no compatibility modules): the paths they had before the subpackages are gone."""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path

import gymnasium
import pettingzoo
import pytest
from gymnasium.envs.registration import load_env_creator

import pz_activetrack
from pz_activetrack.envs import setups as setups_module
from pz_activetrack.envs.env import ActiveTrackingEnv
from pz_activetrack.envs.gym_tracker import TrackerEnv
from pz_activetrack.vector import vector_env

pytestmark = pytest.mark.fast

PUBLIC_NAMES = (
    "parallel_env", "env", "raw_env", "EnvConfig", "CameraConfig", "EpuckSpec", "ObstacleSpec", "WorldConfig",
    "ActiveTrackingEnv", "make_vector_env", "TrackingVectorEnv", "VectorEnvOptions", "ENV_ID", "TRACKER_ENV_ID",
    "TARGET", "TRACKER", "ActiveTrackError", "CheckpointError", "EpisodeStateError", "InvalidActionError",
    "NoRenderingDeviceError", "setups", "__version__",
)
SETUPS_NAMES = ("make_env", "make_parallel_env", "env_kwargs", "SETUPS", "LADDER", "PAPER_SETUPS", "TEAMS",
                "describe", "target_policy", "get_setup")
ENV_ID = "pz_activetrack/ActiveTracking-v0"
TRACKER_ENV_ID = "pz_activetrack/Tracker-v0"
TRACKER_ENTRY_POINT = "pz_activetrack.envs.gym_tracker:TrackerEnv"
# the flat modules of the package before it had subpackages (names not reused by a subpackage)
OLD_MODULES = ("world", "env", "epuck", "epuck_model", "meshes", "obstacles", "visibility", "mask_shader",
               "affinity", "awake", "controllers", "targets", "torch_policy", "portable_inference", "rewards",
               "tracking_error", "state", "teams", "wrappers", "gym_tracker", "vector_env", "vector_worker",
               "shared_batch", "cli", "home", "atomic", "demo", "device_check")


def test_the_package_exports_its_public_names():
    missing = [name for name in PUBLIC_NAMES if not hasattr(pz_activetrack, name)]
    assert not missing, f"pz_activetrack lacks {missing}"
    assert not set(pz_activetrack.__all__) - set(dir(pz_activetrack))
    assert pz_activetrack.raw_env is pz_activetrack.ActiveTrackingEnv is ActiveTrackingEnv
    assert pz_activetrack.make_vector_env is vector_env.make_vector_env
    assert (pz_activetrack.ENV_ID, pz_activetrack.TRACKER_ENV_ID) == (ENV_ID, TRACKER_ENV_ID)
    assert (pz_activetrack.TRACKER, pz_activetrack.TARGET) == ("tracker_0", "target_0")
    assert pz_activetrack.EnvConfig().max_cycles == 1000


def test_parallel_env_and_env_build_the_env():
    par = pz_activetrack.parallel_env(action_type="continuous", reward="hint")  # no scene before reset
    aec = pz_activetrack.env()
    try:
        assert isinstance(par, ActiveTrackingEnv) and par.config.reward == "hint"
        assert par.possible_agents == aec.possible_agents == ["tracker_0", "target_0"]
        assert isinstance(aec.unwrapped, ActiveTrackingEnv)
    finally:
        par.close()
        aec.close()


def test_setups_are_public_as_pz_activetrack_setups():
    # the statements a user writes (ruff's import sorting cannot tell that the alias is first-party)
    # isort: off
    import pz_activetrack.setups as imported
    from pz_activetrack import setups as attribute
    from pz_activetrack.setups import LADDER, PAPER_SETUPS, SETUPS, env_kwargs, make_env, make_parallel_env
    # isort: on

    assert imported is attribute is pz_activetrack.setups is setups_module
    assert importlib.import_module("pz_activetrack.setups") is setups_module
    assert not [name for name in SETUPS_NAMES if not hasattr(pz_activetrack.setups, name)]
    assert PAPER_SETUPS == ("setup1", "setup2", "obstacles")
    assert set(PAPER_SETUPS) | set(LADDER) <= set(SETUPS)
    assert env_kwargs("setup2", max_cycles=50)["max_cycles"] == 50
    tracker_only, both = make_env("setup2"), make_parallel_env("crowd_test")
    try:
        assert tracker_only.possible_agents == ["tracker_0"]
        assert both.possible_agents == ["tracker_0", "target_0"] and both.config.world.distractors == 3
    finally:
        tracker_only.close()
        both.close()
    assert pz_activetrack.setups.make_env is make_env


def test_the_gymnasium_id_and_its_entry_point():
    spec = gymnasium.spec(TRACKER_ENV_ID)
    assert spec.entry_point == TRACKER_ENTRY_POINT
    assert load_env_creator(spec.entry_point) is TrackerEnv
    env = gymnasium.make(TRACKER_ENV_ID, setup="setup1", action_type="continuous")
    try:
        assert isinstance(env.unwrapped, TrackerEnv) and env.unwrapped.config.action_type == "continuous"
    finally:
        env.close()


@pytest.mark.skipif(not hasattr(pettingzoo, "register"), reason="PettingZoo < 1.27 has no registry")
@pytest.mark.parametrize("kind", ["parallel", "aec"])
def test_the_pettingzoo_id(kind):
    env = pettingzoo.make(kind, ENV_ID)
    try:
        assert isinstance(env.unwrapped, ActiveTrackingEnv)
    finally:
        env.close()


@pytest.mark.parametrize("name", OLD_MODULES)
def test_internal_modules_have_no_old_names(name):
    assert importlib.util.find_spec(f"pz_activetrack.{name}") is None


MAX_MODULE_LINES = 600  # a module a reader takes in at once
MAX_SUBPACKAGE_MODULES = 12  # a subpackage with one job


def test_the_library_is_small_modules_in_small_subpackages():
    root = Path(pz_activetrack.__file__).parent
    long = {str(path.relative_to(root)): n for path in root.rglob("*.py")
            if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES}
    assert not long, f"modules over {MAX_MODULE_LINES} lines: {long}"
    crowded = {str(folder.relative_to(root)): n for folder in root.iterdir() if (folder / "__init__.py").is_file()
               if (n := len([p for p in folder.glob("*.py") if p.name != "__init__.py"])) > MAX_SUBPACKAGE_MODULES}
    assert not crowded, f"subpackages over {MAX_SUBPACKAGE_MODULES} modules: {crowded}"


def test_the_vector_env_is_the_one_in_the_public_api():
    """One vector env: make_vector_env; the arenas a worker steps are its building block."""
    from pz_activetrack.vector import arenas

    assert pz_activetrack.make_vector_env is vector_env.make_vector_env
    assert not hasattr(arenas, "VectorTrackingEnv") and hasattr(arenas, "ArenaBatch")

"""Pickling, closing, memory over many resets, and the missing-Vulkan error."""

from __future__ import annotations

import os
import pickle
import resource
import subprocess
import sys

import cloudpickle
import numpy as np
import pytest

import pz_activetrack
from pz_activetrack.sim.world import TrackingWorld


def test_picklable_before_first_reset_and_builds_lazily(closing):
    env = closing(pz_activetrack.parallel_env(action_type="continuous", reward="hint"))
    assert not env._world.built  # no SAPIEN scene until reset
    clone = pickle.loads(cloudpickle.dumps(env))
    assert clone.config == env.config
    obs, _ = clone.reset(seed=0)
    assert obs["tracker_0"].shape == (64, 64, 3)
    clone.close()


def test_picklable_after_reset_as_a_fresh_env(closing):
    env = closing(pz_activetrack.parallel_env())
    a, _ = env.reset(seed=4)
    clone = pickle.loads(pickle.dumps(env))
    with pytest.raises(pz_activetrack.EpisodeStateError, match="before reset"):
        clone.step({"tracker_0": 0, "target_0": np.zeros(2)})
    b, _ = clone.reset(seed=4)
    assert np.array_equal(a["tracker_0"], b["tracker_0"])
    clone.close()


def test_close_frees_the_scene_and_env_can_reset_again(closing):
    env = closing(pz_activetrack.parallel_env())
    env.reset(seed=0)
    env.close()
    assert env._world.scene is None and env.agents == []
    obs, _ = env.reset(seed=0)
    assert obs["tracker_0"].any()


def _rss_mb() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def test_no_memory_growth_over_thousands_of_resets(closing):
    env = closing(pz_activetrack.parallel_env())
    for seed in range(200):  # warm-up: allocator pools, shader caches
        env.reset(seed=seed)
        env.step({"tracker_0": 12, "target_0": np.zeros(2)})
    before = _rss_mb()
    for seed in range(3000):
        env.reset(seed=seed)
        env.step({"tracker_0": 12, "target_0": np.zeros(2)})
    growth = _rss_mb() - before
    env.close()
    assert growth < 20.0, f"RSS grew by {growth:.1f} MB over 3000 resets"


def test_no_memory_growth_over_many_env_lifetimes(closing):
    for _ in range(30):  # warm-up
        w = closing(TrackingWorld(pz_activetrack.EnvConfig()))
        w.reset(np.random.default_rng(0))
        w.tracker_view()
        w.close()
    before = _rss_mb()
    for _ in range(300):
        w = closing(TrackingWorld(pz_activetrack.EnvConfig()))
        w.reset(np.random.default_rng(0))
        w.tracker_view()
        w.close()
    growth = _rss_mb() - before
    assert growth < 30.0, f"RSS grew by {growth:.1f} MB over 300 scene builds"


NO_VULKAN = """
import pz_activetrack                       # importing must work without a device
env = pz_activetrack.parallel_env()          # so must building the (lazy) env
try:
    env.reset(seed=0)
except pz_activetrack.NoRenderingDeviceError as exc:
    print("RAISED:", exc)
else:
    print("NO ERROR")
"""


def test_no_vulkan_device_gives_an_error_naming_the_setup_command(tmp_path):
    # An ICD list that names no driver: the Vulkan loader then finds no device at all.
    missing = tmp_path / "no_such_icd.json"
    env = {**os.environ, "VK_ICD_FILENAMES": str(missing), "VK_DRIVER_FILES": str(missing)}
    result = subprocess.run([sys.executable, "-c", NO_VULKAN], capture_output=True, text=True,
                            env=env, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "RAISED:" in result.stdout, result.stdout + result.stderr
    assert "bash scripts/setup.sh" in result.stdout
    assert "no Vulkan rendering device" in result.stdout
    check = subprocess.run([sys.executable, "-m", "pz_activetrack.tools.device_check"],
                           capture_output=True, text=True, env=env, timeout=120)
    assert check.returncode == 2 and "bash scripts/setup.sh" in check.stderr and len(check.stderr.splitlines()) == 1


def test_render_device_is_chosen_by_environment_variable():
    from pz_activetrack.rendering.renderer import RENDER_DEVICE_ENV

    unknown = subprocess.run([sys.executable, "-c", NO_VULKAN], capture_output=True, text=True, timeout=120,
                             env={**os.environ, RENDER_DEVICE_ENV: "no-such-device"})
    assert "RAISED:" in unknown.stdout and RENDER_DEVICE_ENV in unknown.stdout, unknown.stdout + unknown.stderr
    cpu = subprocess.run([sys.executable, "-c", NO_VULKAN], capture_output=True, text=True, timeout=120,
                         env={**os.environ, RENDER_DEVICE_ENV: "cpu"})
    assert cpu.returncode == 0 and "RAISED:" not in cpu.stdout, cpu.stdout + cpu.stderr

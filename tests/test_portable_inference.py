"""Learned policies act alike on every CPU: the float64 actor gives SB3's deterministic
actions (to float32 rounding), and the same bytes when torch is forced onto other kernels."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pz_activetrack.envs import setups
from pz_activetrack.policies.portable_inference import PortableActor, inference_environment
from pz_activetrack.policies.sb3 import SB3Policy
from train.ppo import TrackerPPO

ROOT = Path(__file__).resolve().parents[1]
CONTINUOUS = ROOT / "trackers" / "setup1_continuous_hint" / "model.zip"
DISCRETE = ROOT / "trackers" / "setup1_discrete_td" / "model.zip"
# kernels other than the default on any x86-64 CPU (issue: a fresh machine replayed other episodes)
PORTABLE_KERNELS = {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "COMPATIBLE", "ONEDNN_MAX_CPU_ISA": "SSE41"}


@pytest.fixture(scope="module")
def frames() -> np.ndarray:
    """Tracker frames of an obstacle episode (the setup where contacts amplify differences)."""
    env = setups.make_env("obstacles", action_type="continuous")
    obs, _ = env.reset(seed=1_000_000)
    images, rng = [obs["tracker_0"]], np.random.default_rng(0)
    while len(images) < 40:
        obs, *_ = env.step({"tracker_0": rng.uniform(-0.3, 0.6, 2).astype(np.float32)})
        if not env.agents:
            obs, _ = env.reset(seed=len(images))
        images.append(obs["tracker_0"])
    env.close()
    return np.stack(images)


@pytest.mark.parametrize("path", [CONTINUOUS, DISCRETE], ids=["continuous", "discrete"])
def test_float64_actor_gives_sb3s_deterministic_actions(path, frames):
    model = TrackerPPO.load(path, device="cpu")
    actor = PortableActor(model.policy)
    for image in frames:
        expected = model.predict(image, deterministic=True)[0]
        got = actor.act(image)
        if np.ndim(expected) == 0:
            assert got == int(expected)
        else:
            assert got.dtype == np.float32 and got.shape == expected.shape
            np.testing.assert_allclose(got, expected, atol=1e-5)
    assert {str(p.dtype) for p in model.policy.parameters()} == {"torch.float32"}  # the model is left as it was


def test_other_kernels_give_the_same_action_bytes(frames, tmp_path):
    np.save(tmp_path / "frames.npy", frames)
    child = (
        "import sys, numpy as np\n"
        "from train.ppo import TrackerPPO\n"
        "from pz_activetrack.policies.portable_inference import PortableActor, inference_environment\n"
        f"actor = PortableActor(TrackerPPO.load({str(CONTINUOUS)!r}, device='cpu').policy)\n"
        f"frames = np.load({str(tmp_path / 'frames.npy')!r})\n"
        f"np.save({str(tmp_path / 'child.npy')!r}, np.stack([actor.act(f) for f in frames]))\n"
        "print(inference_environment()['torch_cpu_capability'])\n"
    )
    env = {**os.environ, **PORTABLE_KERNELS}
    done = subprocess.run([sys.executable, "-c", child], env=env, cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] == "DEFAULT"  # the child really ran torch's portable kernels
    actor = PortableActor(TrackerPPO.load(CONTINUOUS, device="cpu").policy)
    here = np.stack([actor.act(f) for f in frames])
    assert here.tobytes() == np.load(tmp_path / "child.npy").tobytes()


def test_inference_environment_names_the_settings(monkeypatch):
    monkeypatch.setenv("MKL_CBWR", "COMPATIBLE")
    record = inference_environment()
    assert record["actor_dtype"] == "float64"
    assert record["kernel_variables"]["MKL_CBWR"] == "COMPATIBLE"
    assert record["torch_cpu_capability"] in ("DEFAULT", "VSX", "ZVECTOR", "AVX2", "AVX512", "SVE256")


def test_a_gsde_target_runs_in_float64_with_sb3s_actions():
    """The shipped adversary explores with gSDE, whose policy holds autograd tensors that a
    deep copy refuses: the float64 actor is rebuilt from the constructor and the weights."""
    policy = SB3Policy(ROOT / "targets" / "adversary_discrete_negative" / "model.zip")
    assert policy.model.policy.use_sde
    env = setups.make_parallel_env("setup1", target_max_wheel_fraction=0.6, lost_min_pixels=0)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(60):
        target_obs = obs["target_0"] + rng.normal(0, 0.05, obs["target_0"].shape).astype(np.float32)
        np.testing.assert_allclose(policy.act(target_obs), policy.model.predict(target_obs, deterministic=True)[0],
                                   atol=1e-5)
        obs, *_ = env.step({"tracker_0": 12, "target_0": policy.act(obs["target_0"])})
    env.close()

"""What the cameras see: the target in the tracker's image, the overview frame, shaders; where the
renderer's threads run."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import pz_activetrack
from pz_activetrack.rendering import renderer
from pz_activetrack.sim import world as world_module
from pz_activetrack.sim.epuck import TARGET_COLOR


def red_mask(image: np.ndarray) -> np.ndarray:
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return (r > 90) & (r > 2 * g) & (r > 2 * b)


@pytest.mark.parametrize("shader", ["minimal", "default"])
def test_tracker_sees_the_red_target_where_it_is(shader, artifacts, closing):
    env = closing(pz_activetrack.parallel_env(camera={"shader": shader}))
    env.reset(seed=0)
    env._world.robots["tracker_0"].place(0.0, 0.0, 0.0)
    env._world.robots["target_0"].place(0.2, 0.0, 0.0)
    obs, *_ = env.step({"tracker_0": 12, "target_0": np.zeros(2)})
    image = obs["tracker_0"]
    Image.fromarray(np.kron(image, np.ones((4, 4, 1), np.uint8))).save(artifacts / f"tracker_view_{shader}.png")
    mask = red_mask(image)
    info_pixels = env.step({"tracker_0": 12, "target_0": np.zeros(2)})[4]["tracker_0"]["target_pixels"]
    # the segmentation counts the red body plus the target's black wheels: the red
    # pixels (the target is the only red thing) are most of it, never more
    assert 0.8 * info_pixels <= int(mask.sum()) <= info_pixels
    cols = np.nonzero(mask.any(axis=0))[0]
    assert abs((cols.min() + cols.max()) / 2 - 31.5) < 2  # centred horizontally
    # 0.074 m wide at 0.17 m from the camera: 2 atan(0.037 / 0.17) / 0.84 * 64 = 33 px
    assert 28 <= cols.max() - cols.min() + 1 <= 38
    # the floor is textured: the lower rows show both checker shades
    floor = image[-8:].reshape(-1, 3).astype(int).sum(axis=1)
    assert floor.max() - floor.min() > 60


def test_target_to_the_left_appears_on_the_left(closing):
    env = closing(pz_activetrack.parallel_env())
    env.reset(seed=0)
    env._world.robots["tracker_0"].place(0.0, 0.0, 0.0)
    env._world.robots["target_0"].place(0.3, 0.08, 0.0)  # left of the optical axis
    obs, _, _, _, infos = env.step({"tracker_0": 12, "target_0": np.zeros(2)})
    cols = np.nonzero(red_mask(obs["tracker_0"]).any(axis=0))[0]
    assert infos["tracker_0"]["bearing_rad"] > 0
    assert cols.mean() < 28


def test_rgb_array_overview_frame(artifacts, closing):
    env = closing(pz_activetrack.parallel_env(render_mode="rgb_array", render_size_px=320))
    env.reset(seed=1)
    for _ in range(20):
        env.step({"tracker_0": 12, "target_0": np.full(2, 0.3)})
    frame = env.render()
    assert frame.shape == (320, 320, 3) and frame.dtype == np.uint8
    Image.fromarray(frame).save(artifacts / "overview.png")
    # the inset (top-left, white border) holds the tracker's view, scaled up
    view = env._world.tracker_view()[0]
    scale = 320 // (3 * 64)
    assert np.array_equal(frame[2:2 + 64 * scale:scale, 2:2 + 64 * scale:scale], view)
    # the top-down part shows the red target
    assert red_mask(frame[150:, 150:]).sum() + red_mask(frame[:, 150:]).sum() > 50


def test_rgb_of_a_picture_is_its_first_three_channels():
    picture = np.random.default_rng(0).integers(0, 256, (64, 48, 4), dtype=np.uint8)
    mirrored = picture[:, ::-1]  # not contiguous
    for source, expected in ((picture, picture), (mirrored, mirrored), (picture.astype(np.float32) / 255.0, picture)):
        rgb = world_module._rgb_uint8(source)
        assert rgb.dtype == np.uint8 and rgb.shape == (64, 48, 3) and rgb.flags.c_contiguous
        assert np.array_equal(rgb, expected[..., :3])


def test_target_colour_is_distinct():
    r, g, b, _ = TARGET_COLOR
    assert r > 0.8 and g < 0.2 and b < 0.2


_FOLLOW_PROBE = """
import os, numpy as np, pz_activetrack
from pz_activetrack.rendering import affinity, renderer
env = pz_activetrack.parallel_env(); env.reset(seed=0)
if "llvmpipe" not in renderer.device_summary():
    print("SKIP"); raise SystemExit
follower = renderer._follower
assert follower is not None and follower.threads
assert all(tid in affinity.thread_ids() for tid in follower.threads)
allowed = os.sched_getaffinity(0)
for core in sorted(allowed)[:2]:
    os.sched_setaffinity(0, {core})  # as if the scheduler had moved this thread there
    env.step({"tracker_0": 12, "target_0": np.zeros(2)})
    assert all(os.sched_getaffinity(tid) == {core} for tid in follower.threads), core
os.sched_setaffinity(0, allowed)
env.step({"tracker_0": 12, "target_0": np.zeros(2)})
assert os.sched_getaffinity(0) == allowed  # this thread was only ever moved by the probe
print("OK")
"""


def _probe(script: str, **env: str) -> str:
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                          cwd=Path(__file__).resolve().parents[1], env={**os.environ, **env})
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.strip().splitlines()[-1]


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
                    reason="Linux, 2 cores or more")
def test_render_threads_follow_the_stepping_threads_core_when_asked():
    """With PZ_ACTIVETRACK_RENDER_AFFINITY=follow, lavapipe's threads are moved to the core
    the env steps on and follow it when it moves; the stepping thread is never restricted."""
    result = _probe(_FOLLOW_PROBE, **{renderer.RENDER_AFFINITY_ENV: "follow"})
    if result == "SKIP":
        pytest.skip("the renderer's threads follow only on lavapipe")
    assert result == "OK"


_PIN_PROBE = """
import os, numpy as np, pz_activetrack
from pz_activetrack.rendering import affinity
env = pz_activetrack.parallel_env(); env.reset(seed=0)
env.step({"tracker_0": 12, "target_0": np.zeros(2)})
masks = {tid: frozenset(os.sched_getaffinity(tid)) for tid in affinity.thread_ids()}
assert len(masks) > 1, masks  # the renderer's threads exist
assert len(set(masks.values())) == 1 and len(next(iter(masks.values()))) == 1, masks
print(sorted(next(iter(masks.values())))[0])
"""


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
                    reason="Linux, 2 cores or more")
def test_pin_puts_every_thread_of_the_process_on_one_core():
    """With PZ_ACTIVETRACK_RENDER_AFFINITY=pin, the stepping thread and the renderer's threads
    share one core of those the process may use, and the env steps there."""
    core = int(_probe(_PIN_PROBE, **{renderer.RENDER_AFFINITY_ENV: "pin"}))
    assert core in os.sched_getaffinity(0)


def test_an_unknown_render_affinity_is_a_clear_error():
    probe = "import pz_activetrack\npz_activetrack.parallel_env().reset(seed=0)\n"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300,
                          cwd=Path(__file__).resolve().parents[1],
                          env={**os.environ, renderer.RENDER_AFFINITY_ENV: "pinned"})
    assert done.returncode != 0
    assert "PZ_ACTIVETRACK_RENDER_AFFINITY='pinned': choose one of ('follow', 'free', 'pin')" in done.stderr


def test_render_threads_stay_free_by_default():
    probe = ("import numpy as np, pz_activetrack\nfrom pz_activetrack.rendering import renderer\n"
             "env = pz_activetrack.parallel_env(); env.reset(seed=0)\n"
             "env.step({'tracker_0': 12, 'target_0': np.zeros(2)})\nprint(renderer._follower is None)\n")
    environment = {k: v for k, v in os.environ.items() if k != renderer.RENDER_AFFINITY_ENV}
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300,
                          cwd=Path(__file__).resolve().parents[1], env=environment)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1] == "True"

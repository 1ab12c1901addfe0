"""The target-mask shader: same images and same target-pixel counts as SAPIEN's
``minimal`` shader with its segmentation picture, in one readback."""

from __future__ import annotations

import numpy as np
import pytest

from pz_activetrack.envs import setups
from pz_activetrack.rendering import mask_shader


def _play(setup: str, mask: bool, episodes: int, steps: int, shader: str = "minimal"):
    env = setups.make_parallel_env(setup, action_type="continuous", max_cycles=steps,
                                   camera={"target_mask_in_alpha": mask, "shader": shader})
    rng = np.random.default_rng(3)
    record = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=100 + episode)
        assert env._world._target_mask is mask
        record.append((obs["tracker_0"].copy(),))
        while env.agents:
            actions = {"tracker_0": rng.uniform(-1, 1, 2).astype(np.float32),
                       "target_0": rng.uniform(-1, 1, 2).astype(np.float32)}
            obs, rewards, terms, truncs, infos = env.step(actions)
            record.append((obs["tracker_0"].copy(), rewards["tracker_0"], terms["tracker_0"],
                           truncs["tracker_0"], infos["tracker_0"]["target_pixels"],
                           infos["tracker_0"]["distractor_pixels"]))
    env.close()
    return record


# setup1: the paper's coloured robots; obstacles: scene rebuilt per layout, both shaders;
# crowd_test: e-puck models, distractors, randomised floors, lights and camera model
@pytest.mark.parametrize("setup, shader", [("setup1", "minimal"), ("obstacles", "minimal"), ("obstacles", "default"),
                                           ("crowd_test", "minimal")])
def test_mask_shader_plays_the_same_episodes_as_the_segmentation_picture(setup, shader):
    with_mask = _play(setup, True, episodes=6, steps=60, shader=shader)
    with_segmentation = _play(setup, False, episodes=6, steps=60, shader=shader)
    assert len(with_mask) == len(with_segmentation)
    pixels, distractor_pixels = [], []
    for a, b in zip(with_mask, with_segmentation, strict=True):
        assert np.array_equal(a[0], b[0])  # the camera image, bit for bit
        assert a[1:] == b[1:]  # reward, termination, truncation, visible target pixels
        pixels += a[4:5]
        distractor_pixels += a[5:]
    # not vacuous: random driving loses the target (0 pixels) and sees it near and far
    assert min(pixels) == 0 and max(pixels) > 300 and any(0 < p < 100 for p in pixels)
    if setup == "crowd_test":
        assert max(distractor_pixels) > 50


@pytest.mark.fast
@pytest.mark.parametrize("base", ["minimal", "default"])
def test_every_edit_finds_its_line_in_the_installed_sapien(base):
    sources = mask_shader.derive_sources(mask_shader.sapien_shader_root() / base, base)
    assert sources is not None
    if base == "minimal":  # one pass: the packed colour + mask is the G-buffer's only output
        assert f"out{mask_shader.PACKED_PICTURE} = packUnorm4x8(" in sources["gbuffer.frag"]
        assert "outColorRaw" not in sources["gbuffer.frag"] and "outPositionSegmentation" not in sources["gbuffer.frag"]
        assert not set(mask_shader.DROPPED["minimal"]) & set(sources)
        # no environment map is set: the image-based lighting that would sample it is gone
        assert "color += diffuseIBL" not in sources["gbuffer.frag"]
        assert "color += specularIBL" not in sources["gbuffer.frag"]
    else:
        assert "samplerTargetMask" in sources["composite0.frag"] and "outTargetMask =" in sources["gbuffer.frag"]
    block = sources["gbuffer.vert" if base == "minimal" else "object_set.glsl"]
    assert f"int {mask_shader.MASK_PROPERTY};" in block


def test_changed_sapien_shader_falls_back_to_segmentation(tmp_path, monkeypatch):
    fake = tmp_path / "vulkan_shader"
    (fake / "minimal").mkdir(parents=True)
    (fake / "common").mkdir()
    for path in (mask_shader.sapien_shader_root() / "minimal").iterdir():
        (fake / "minimal" / path.name).write_text(path.read_text().replace("outColorRaw", "outColorLinear"))
    monkeypatch.setattr(mask_shader, "sapien_shader_root", lambda: fake)
    with pytest.warns(RuntimeWarning, match="segmentation picture instead"):
        assert mask_shader.mask_shader_dir() is None


def test_shader_folder_is_made_once_in_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PZ_ACTIVETRACK_CACHE", str(tmp_path))
    monkeypatch.setattr(mask_shader, "_cached", {})
    first = mask_shader.mask_shader_dir()
    assert first is not None and first.is_relative_to(tmp_path)
    assert (first / "gbuffer.frag").is_file() and (first.parent / "common" / "lights.glsl").is_file()
    monkeypatch.setattr(mask_shader, "_cached", {})
    assert mask_shader.mask_shader_dir() == first
    assert not [p for p in (tmp_path / "shaders").iterdir() if p.name.startswith(".staging")]


def test_unwritable_cache_falls_back_to_segmentation(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("PZ_ACTIVETRACK_CACHE", str(blocker / "cache"))  # below a file: mkdir fails
    monkeypatch.setattr(mask_shader, "_cached", {})
    with pytest.warns(RuntimeWarning, match="PZ_ACTIVETRACK_CACHE"):
        assert mask_shader.mask_shader_dir() is None

"""The throughput benchmark runs each part in its own process and reports every figure."""

from __future__ import annotations

import json
import os

import pytest

from benchmarks import lighting, phases, scene_edits
from benchmarks.awake import main as awake_main
from benchmarks.bench import known_part, main, split_part
from benchmarks.scheduling import main as scheduling_main
from benchmarks.threads import main as threads_main
from pz_activetrack import awake, mask_shader
from pz_activetrack.awake import KEEP_AWAKE_ENV
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.rendering import RENDER_AFFINITY_ENV


def test_benchmark_reports_floor_env_ratio_reset_and_memory(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["--parts", "minimal", "wrapper", "arenas-2", "--steps", "60", "--warmup", "20", "--rounds", "2",
                 "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    rows = {r["part"]: r for r in data["results"]}
    assert set(rows) == {"minimal", "wrapper", "arenas-2"} and not any("error" in r for r in rows.values())
    shader = rows["minimal"]
    # the env does the floor loop's work and more: it cannot be much faster than the floor
    assert shader["steps_per_s"] > 50 and 0.3 < shader["ratio_to_floor"] < 1.1
    assert shader["reset_ms"] > 0
    assert all(100 < r["peak_rss_mb"] < 8000 for r in rows.values())
    printed = capsys.readouterr().out
    assert "| arenas-2 |" in printed and "Vulkan device" in printed


def test_steered_part_keeps_the_target_for_the_whole_run(tmp_path):
    """``steered-SETUP`` drives the tracker with the privileged controller: no episode ends
    within a run far shorter than an episode, unlike random actions (``level-SETUP``)."""
    out = tmp_path / "bench.json"
    assert main(["--parts", "steered-setup1", "--steps", "150", "--warmup", "20", "--quiet", "--out", str(out)]) == 0
    (row,) = json.loads(out.read_text())["results"]
    assert "error" not in row and row["steps_per_s"] > 50
    assert row["steps_per_episode"] == 170  # warm-up and timed steps, one episode


def test_lockstep_processes_step_together():
    from benchmarks.parallel import measure_arena_processes

    locked = measure_arena_processes(4, 2, warmup=5, window_s=1.0, lockstep=True)
    fast, slow = sorted(locked["per_process_steps_per_s"], reverse=True)
    assert slow > 0 and fast / slow < 1.05  # the same steps in (almost) the same time
    assert locked["steps_per_s"] == pytest.approx(fast + slow)
    with pytest.raises(ValueError, match="multiple of W"):
        measure_arena_processes(5, 2, warmup=5, window_s=0.5, lockstep=False)


def test_vector_part_reports_the_parents_cpu_time_per_env_step():
    from benchmarks.parallel import measure_vector

    result = measure_vector(4, 2, warmup=8, window_s=1.0)
    wall_us_per_env_step = 1e6 / result["steps_per_s"]
    # the parent only sends actions and gathers results: busy for a small part of each step, never more than all
    assert 0 < result["parent_cpu_us_per_env_step"] < wall_us_per_env_step


def test_thread_profile_splits_the_step_between_python_and_the_renderer(tmp_path):
    out = tmp_path / "threads.json"
    assert threads_main(["--steps", "800", "--warmup", "50", "--quiet", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    (stepping,) = [t["cpu_ms_per_step"] for t in data["threads"] if t["thread"] == "the stepping (Python) thread"]
    others = [t["cpu_ms_per_step"] for t in data["threads"] if t["thread"] != "the stepping (Python) thread"]
    assert stepping > 0.05
    assert max(others) > 0.05  # the Vulkan submit thread executes the camera's frames
    # no thread is busier than the wall clock, and all of them together fit on the machine's cores
    assert max(stepping, *others) <= data["wall_ms_per_step"] * 1.05
    assert data["cpu_ms_per_step_all_threads"] <= data["wall_ms_per_step"] * (os.cpu_count() or 1) * 1.05


@pytest.mark.fast
def test_suffixes_name_the_setting_their_part_runs_with():
    assert split_part("independent-2-pin") == ("independent-2", {RENDER_AFFINITY_ENV: "pin"})
    assert split_part("minimal-follow") == ("minimal", {RENDER_AFFINITY_ENV: "follow"})
    assert split_part("vector-8x2-awake") == ("vector-8x2", {KEEP_AWAKE_ENV: "1"})
    assert split_part("vector-8x2-nopin") == ("vector-8x2-nopin", {})  # its own part, not a suffix
    assert known_part("level-crowd_test-pin") and known_part("vector-8x2-nopin")
    assert not known_part("minimal-pinned")


@pytest.mark.skipif(not hasattr(os, "memfd_create"), reason="Linux only")
def test_awake_benchmark_compares_the_settings_in_one_process_and_against_independent_ones(tmp_path):
    out = tmp_path / "awake.json"
    assert awake_main(["--setups", "setup1", "--block", "20", "--blocks", "2", "--num-envs", "2", "--window", "0.5",
                       "--rounds", "1", "--quiet", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    rates = data["one_process"]["setup1"]["env_steps_per_s"]
    assert set(rates) == {"plain", "awake"} and all(rate > 50 for rate in rates.values())
    assert data["one_process"]["setup1"]["over_plain"]["awake"] == pytest.approx(rates["awake"] / rates["plain"],
                                                                                abs=1e-3)
    vector = data["vector"]
    assert vector["independent_env_steps_per_s"] > 50 and len(vector["independent_windows"]) == 1
    assert all(rate > 50 for rate in vector["vector_env_steps_per_s"].values())
    assert not awake.requested() and awake._waker is None  # nothing left running or set


@pytest.mark.skipif(not hasattr(os, "SCHED_BATCH"), reason="Linux only")
def test_scheduling_benchmark_times_both_policies_on_one_vector_env(tmp_path):
    out = tmp_path / "scheduling.json"
    assert scheduling_main(["--num-envs", "2", "--block", "10", "--blocks", "2", "--quiet", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["num_workers"] == 2 and set(data["env_steps_per_s"]) == {"other", "batch"}
    assert all(rate > 50 for rate in data["env_steps_per_s"].values())
    assert all(0 < ms < 50 for ms in data["step_async_ms_per_step"].values())
    rates = data["env_steps_per_s"]
    assert data["batch_over_other"] == pytest.approx(rates["batch"] / rates["other"], abs=1e-3)


def test_lighting_benchmark_times_both_shaders_on_the_same_frames(tmp_path):
    out = tmp_path / "lighting.json"
    assert lighting.main(["--setups", "setup1", "--scenes", "2", "--drive-steps", "5", "--block", "10",
                          "--blocks", "2", "--env-setups", "obstacles", "--env-round", "40", "--env-rounds", "2",
                          "--quiet", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    ms = data["setups"]["setup1"]["ms_per_frame"]
    assert set(ms) == {"without", "with"} and all(0.01 < v < 50 for v in ms.values())
    assert data["setups"]["setup1"]["ms_without_over_with"] == pytest.approx(ms["without"] / ms["with"], abs=2e-3)
    assert data["frames_per_shader_and_setup"] == 40
    # a new obstacle layout at every reset (new obstacle visuals): the envs still compare frame for frame
    rates = data["envs"]["obstacles"]["env_steps_per_s"]
    assert set(rates) == {"without", "with"} and all(rate > 20 for rate in rates.values())
    assert data["env_steps_per_shader_and_setup"] == 80


@pytest.mark.parametrize("where", ["frames", "envs"])
def test_lighting_benchmark_stops_when_the_shaders_draw_different_frames(where, tmp_path, monkeypatch):
    sources = mask_shader.derive_sources(mask_shader.sapien_shader_root() / "minimal", "minimal")
    gamma = "pow(color, vec3(1/2.2))"
    assert gamma in sources["gbuffer.frag"]
    sources["gbuffer.frag"] = sources["gbuffer.frag"].replace(gamma, "pow(color, vec3(1/1.8))")
    monkeypatch.setenv("PZ_ACTIVETRACK_CACHE", str(tmp_path / "cache"))
    brighter = mask_shader.write_shader("minimal", sources)
    monkeypatch.setattr(lighting, "with_lighting_shader", lambda: brighter)
    out = tmp_path / "lighting.json"
    with pytest.raises(RuntimeError, match="frames differ"):
        lighting.measure(lighting.LightingCommand(
            setups=("setup1",) if where == "frames" else (), scenes=1, block=2, blocks=1,
            env_setups=("setup1",) if where == "envs" else (), env_round=5, env_rounds=1, quiet=True, out=out))
    assert not out.exists()


def test_scene_edits_benchmark_times_every_edit_on_the_same_episodes(tmp_path):
    out = tmp_path / "edits.json"
    assert scene_edits.main(["--round-steps", "30", "--rounds", "2", "--quiet", "--out", str(out)]) == 0
    edits = json.loads(out.read_text())["edits"]
    assert set(edits) == set(scene_edits.EDITS)
    for row in edits.values():
        assert row["take_picture_us_median"] > 0 and row["take_picture_cpu_us_mean"] > 0 and row["env_steps_per_s"] > 50


def test_scene_edits_benchmark_stops_when_an_edit_changes_the_picture(tmp_path, monkeypatch):
    plain = scene_edits.apply_edit

    def visible(world, edit):  # the light dimmed: a change every frame shows
        plain(world, edit)
        if edit == "light_in_place":
            world._light.color = [0.1, 0.1, 0.1]

    monkeypatch.setattr(scene_edits, "apply_edit", visible)
    out = tmp_path / "edits.json"
    with pytest.raises(RuntimeError, match="light_in_place"):
        scene_edits.measure(scene_edits.SceneEditsCommand(round_steps=10, rounds=1, quiet=True, out=out))
    assert not out.exists()


def test_scene_edits_benchmark_refuses_setups_that_build_a_scene_per_episode(tmp_path):
    for setup in ("obstacles", "crowd_test", "randomized_test"):
        with pytest.raises(ConfigError, match="new scene for every episode"):
            scene_edits.SceneEditsCommand(setup=setup, out=tmp_path / "edits.json")


def test_phases_benchmark_accounts_for_the_step_and_the_frames_visuals(tmp_path):
    out = tmp_path / "phases.json"
    assert phases.main(["--setups", "setup2", "crowd_test", "--rounds", "1", "--round-steps", "200", "--warmup", "20",
                        "--frames", "20", "--quiet", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    runs = {(r["setup"], r["mode"]): r for r in data["runs"]}
    assert set(runs) == {(s, m) for s in ("setup2", "crowd_test") for m in phases.MODES}
    for run in runs.values():
        parts = run["ms_per_step"]
        assert set(parts) == set(phases.PHASES) and all(v >= 0 for v in parts.values())
        # the parts are the whole step: their sum is the wall time, less the loop's own overhead
        assert 0.85 * run["wall_ms_per_step"] <= sum(parts.values()) <= 1.01 * run["wall_ms_per_step"]
        assert parts["frame_wait"] > 0 and parts["actions_physics"] > 0
    # a random tracker loses the target within tens of steps; the crowd level builds a new scene
    # for every episode: milliseconds a reset
    crowd = runs[("crowd_test", "random")]
    assert crowd["resets"] >= 1 and crowd["ms_per_step"]["reset"] * crowd["steps"] / crowd["resets"] > 1.0
    frames = data["frame_ms"]
    assert "without the distractors" in frames["crowd_test"] and "without the distractors" not in frames["setup2"]
    assert all(ms > 0 for costs in frames.values() for ms in costs.values())


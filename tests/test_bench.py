"""The throughput benchmark runs each part in its own process and reports every figure."""

from __future__ import annotations

import json

import pytest

from benchmarks.bench import known_part, main, split_part
from pz_activetrack.rendering.awake import KEEP_AWAKE_ENV
from pz_activetrack.rendering.renderer import RENDER_AFFINITY_ENV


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


@pytest.mark.fast
def test_suffixes_name_the_setting_their_part_runs_with():
    assert split_part("independent-2-pin") == ("independent-2", {RENDER_AFFINITY_ENV: "pin"})
    assert split_part("minimal-follow") == ("minimal", {RENDER_AFFINITY_ENV: "follow"})
    assert split_part("vector-8x2-awake") == ("vector-8x2", {KEEP_AWAKE_ENV: "1"})
    assert split_part("vector-8x2-nopin") == ("vector-8x2-nopin", {})  # its own part, not a suffix
    assert known_part("level-crowd_test-pin") and known_part("vector-8x2-nopin")
    assert not known_part("minimal-pinned")

"""The helpers that keep a process's cores awake while its envs step (pz_activetrack.rendering.awake)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pz_activetrack.rendering import awake

linux_only = pytest.mark.skipif(not hasattr(os, "memfd_create") or not hasattr(os, "SCHED_IDLE"),
                                reason="Linux only (memfd_create, SCHED_IDLE)")
ROOT = Path(__file__).resolve().parents[1]


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def idle_share(seconds: float = 0.5) -> float:
    """The share of all cores' time that was idle over ``seconds`` (/proc/stat)."""
    def totals() -> tuple[int, int]:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
        return fields[3] + fields[4], sum(fields)  # idle + iowait, all
    idle0, all0 = totals()
    time.sleep(seconds)
    idle1, all1 = totals()
    return (idle1 - idle0) / max(all1 - all0, 1)


@linux_only
def test_helpers_spin_on_their_core_at_idle_priority_only_while_touched():
    # SCHED_IDLE helpers run only on cores nothing else wants: on a machine whose cores are
    # busy (other jobs, a parallel test run) they cannot spin, and the measurement says nothing
    if (share := idle_share()) < 0.5:
        pytest.skip(f"the cores are {1 - share:.0%} busy: SCHED_IDLE helpers only run on idle cores")
    cores = sorted(os.sched_getaffinity(0))
    waker = awake.CoreWaker(cores)
    try:
        assert len(waker.pids) == len(cores)
        for pid, core in zip(waker.pids, cores, strict=True):
            assert os.sched_getscheduler(pid) == os.SCHED_IDLE
            assert os.sched_getaffinity(pid) == {core}
            assert Path(f"/proc/{pid}/comm").read_text().strip() == awake.HELPER_NAME.decode()
        before = [cpu_s(pid) for pid in waker.pids]
        end = time.monotonic() + 0.6
        while time.monotonic() < end:  # an env stepping: one touch a millisecond
            waker.touch()
            time.sleep(0.001)
        busy = [cpu_s(pid) - b for pid, b in zip(waker.pids, before, strict=True)]
        assert sum(busy) > 0.15, busy  # they spun on the idle cores
        time.sleep(awake.IDLE_AFTER_S * 2)
        before = [cpu_s(pid) for pid in waker.pids]
        time.sleep(0.6)
        idle = [cpu_s(pid) - b for pid, b in zip(waker.pids, before, strict=True)]
        assert max(idle) <= 0.05, idle  # no step: they sleep
    finally:
        waker.stop()
    assert all(not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text().split()[2]
               for pid in waker.pids)


@linux_only
def test_helpers_exit_when_the_process_that_started_them_dies():
    probe = ("import os\nfrom pz_activetrack.rendering import awake\n"
             "w = awake.CoreWaker([sorted(os.sched_getaffinity(0))[0]])\nprint(w.pids[0], flush=True)\nos._exit(0)\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    pid = int(done.stdout.split()[0])
    deadline = time.monotonic() + 5
    while Path(f"/proc/{pid}").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not Path(f"/proc/{pid}").exists()


_EPISODE = """
import hashlib, os, numpy as np
from pz_activetrack.envs import setups
from pz_activetrack.rendering import awake
env = setups.make_env("setup2"); env.reset(seed=3)
space = env.unwrapped.action_space("tracker_0"); space.seed(3)
digest = hashlib.sha256()
for _ in range(60):
    if not env.agents:
        env.reset()
    obs, reward, _, _, info = env.step({"tracker_0": space.sample()})
    digest.update(obs["tracker_0"].tobytes()); digest.update(np.float64(reward["tracker_0"]).tobytes())
    digest.update(repr(sorted(info["tracker_0"].items())).encode())
print(awake._waker is not None, digest.hexdigest())
"""


@linux_only
def test_the_environment_variable_starts_helpers_and_changes_no_episode():
    def run(value: str) -> list[str]:
        done = subprocess.run([sys.executable, "-c", _EPISODE], capture_output=True, text=True, timeout=300,
                              cwd=ROOT, env={**os.environ, awake.KEEP_AWAKE_ENV: value})
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stdout.split()[-2:]

    (started_on, with_helpers), (started_off, without) = run("1"), run("0")
    assert started_on == "True" and started_off == "False"
    assert with_helpers == without


@pytest.mark.fast
def test_a_bad_keep_awake_value_is_a_clear_error(monkeypatch):
    monkeypatch.setenv(awake.KEEP_AWAKE_ENV, "yes")
    with pytest.raises(ValueError, match=r"PZ_ACTIVETRACK_KEEP_CORES_AWAKE='yes': use 1 .* or 0"):
        awake.requested()
    monkeypatch.setenv(awake.KEEP_AWAKE_ENV, "1")
    assert awake.requested()
    monkeypatch.delenv(awake.KEEP_AWAKE_ENV)
    assert not awake.requested()


@pytest.mark.fast
def test_guest_halt_polling_is_read_or_absent(tmp_path, monkeypatch):
    monkeypatch.setattr(awake, "HALT_POLL_PATH", tmp_path / "guest_halt_poll_ns")
    assert awake.guest_halt_poll_ns() is None
    (tmp_path / "guest_halt_poll_ns").write_text("200000\n")
    assert awake.guest_halt_poll_ns() == 200000

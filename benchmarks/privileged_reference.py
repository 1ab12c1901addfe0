"""How the privileged PI tracker does on each setup: the task is solvable under the
speed limits. ``python -m benchmarks.privileged_reference --episodes 10``

Per setup: episodes that reach 1000 steps, mean steps, mean distance error (m), and for
the obstacle setup how often the target met obstacles and touched one. Writes
``benchmarks/results/privileged_reference.json``.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pz_activetrack.envs import setups
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.policies.controllers import PrivilegedTracker
from pz_activetrack.tools.atomic import write_json_atomic
from pz_activetrack.tools.cli import OutputOptions, check_writable_file, info, parse, progress_bar, run_main

PROG = "python -m benchmarks.privileged_reference"


def run(setup: str, episodes: int) -> dict:
    env = setups.make_parallel_env(setup)
    tracker, target = PrivilegedTracker(env.config), setups.target_policy(setup)
    steps, errors, met, hit = [], [], 0, 0
    for episode in progress_bar(range(episodes), desc=setup, unit="episode"):
        obs, infos = env.reset(seed=episode)
        tracker.reset()
        target.reset(seed=10_000 + episode)
        n, e, touched = 0, [], False
        while env.agents:
            obs, _, _, _, infos = env.step({
                "tracker_0": tracker.act(infos["tracker_0"]),
                "target_0": target.act(obs["target_0"]),
            })
            n += 1
            e.append(infos["tracker_0"]["distance_error"])
            if setup == "obstacles":
                touched = touched or env._world.touching("target_0", "obstacle")
        steps.append(n)
        errors.append(float(np.mean(e)))
        met += getattr(target, "avoiding_steps", 0) > 0
        hit += touched
    env.close()
    result = {"setup": setup, "episodes": episodes, "full_episodes": int(sum(s == 1000 for s in steps)),
              "mean_steps": float(np.mean(steps)), "mean_distance_error_m": float(np.mean(errors))}
    if setup == "obstacles":
        result.update(target_met_obstacles=int(met), target_touched_obstacle=int(hit))
    return result


@dataclass(frozen=True)
class ReferenceCommand(OutputOptions):
    """How the privileged PI tracker does on each setup (see the module docstring of
    benchmarks.privileged_reference)."""

    episodes: int = 10
    """episodes per setup"""
    out: Path = Path("benchmarks/results/privileged_reference.json")
    """the JSON file written"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.episodes < 1:
            raise ConfigError(f"--episodes must be >= 1, got {self.episodes}")


def main(argv: list[str] | None = None) -> int:
    def body(args: list[str]) -> int:
        c = parse(ReferenceCommand, args, PROG)
        check_writable_file(c.out)
        results = [run(s, c.episodes) for s in ("setup1", "setup2", "obstacles")]
        write_json_atomic(c.out, {"results": results})
        info(json.dumps(results, indent=2))
        return 0

    return run_main(PROG, body, argv)


if __name__ == "__main__":
    sys.exit(main())

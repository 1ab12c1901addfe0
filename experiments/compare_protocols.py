"""Paper protocol against the rollout protocol: ``python -m experiments.compare_protocols``.

For each (action type, reward) asked for, train one tracker per protocol and seed with
the same gamma and budget (:class:`train.config.TrainConfig`, ``--protocol paper`` or
``rollout``), then evaluate each on ``--episodes`` fixed-seed setup-1 episodes
(deterministic actions, evaluation seeds). Finished runs and evaluations are kept and
skipped when the command runs again; results go to ``OUT/results.json`` and
``OUT/results.md`` after every evaluation (atomically).
"""

from __future__ import annotations

import itertools
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from eval.runner import evaluate_run
from pz_activetrack.config import ACTION_TYPES, REWARD_TYPES
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.tools.atomic import write_json_atomic, write_text_atomic
from pz_activetrack.tools.cli import OutputOptions, check_writable, info, parse, removed_if_unused, run_main
from train.config import PROTOCOLS, ActionTypeName, ProtocolName, RewardName, TrainConfig
from train.run import train

PROG = "python -m experiments.compare_protocols"


@dataclass(frozen=True)
class CompareConfig(OutputOptions):
    """Train with each protocol on the same budget and gamma, evaluate on setup 1."""

    out: Path = Path("runs/protocols")
    """output folder (runs, results.json, results.md)"""
    action_types: tuple[ActionTypeName, ...] = ACTION_TYPES
    """action types"""
    rewards: tuple[RewardName, ...] = REWARD_TYPES
    """rewards"""
    protocols: tuple[ProtocolName, ...] = PROTOCOLS
    """protocols to compare"""
    seeds: tuple[int, ...] = (0,)
    """training seeds"""
    timesteps: int = 30_000
    """training budget in env steps, the same for every run"""
    episodes: int = 20
    """evaluation episodes per run (setup 1, evaluation seeds)"""
    torch_threads: int = 1
    """torch threads per training (1 leaves a core for the env's renderer)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        for seed in self.seeds:  # the runs' own checks, before the first run
            TrainConfig(seed=seed, timesteps=self.timesteps, torch_threads=self.torch_threads)
        if self.episodes < 1:
            raise ConfigError(f"--episodes must be >= 1, got {self.episodes}")


def main(argv: list[str] | None = None) -> int:
    def body(args: list[str]) -> int:
        c = parse(CompareConfig, args, PROG)
        check_writable(c.out)
        # a comparison that fails before its first training episode (no Vulkan device) leaves no folder
        with removed_if_unused(c.out, used=lambda: any(c.out.glob("*/episodes.csv"))):
            return compare(c)

    return run_main(PROG, body, argv)


def compare(c: CompareConfig) -> int:
    results_path = c.out / "results.json"
    results = json.loads(results_path.read_text())["results"] if results_path.exists() else []
    done = {(r["action_type"], r["reward"], r["protocol"], r["seed"]) for r in results}
    for action_type, reward, protocol, seed in itertools.product(c.action_types, c.rewards, c.protocols, c.seeds):
        if (action_type, reward, protocol, seed) in done:
            continue
        run = c.out / f"{protocol}_{action_type}_{reward}_seed{seed}"
        cfg = TrainConfig(action_type=action_type, reward=reward, protocol=protocol, seed=seed,
                          timesteps=c.timesteps, torch_threads=c.torch_threads)
        started = time.perf_counter()
        if not (run / "model.zip").exists():
            train(cfg, run, resume=(run / "checkpoints" / "last.zip").exists(), progress=False)
        train_s = time.perf_counter() - started
        result = evaluate_run(run, c.episodes)
        saved = json.loads((run / "config.json").read_text())
        # a run trained earlier (or elsewhere, e.g. by experiments.seeds) in one go carries its own time
        trained = saved["result"]
        if trained.get("steps_this_run") == trained.get("timesteps"):
            train_s = trained["wall_clock_s_this_run"]
        results.append({"action_type": action_type, "reward": reward, "protocol": protocol, "seed": seed,
                         "gamma": saved["train"]["gamma"], "timesteps": c.timesteps,
                         "training_episodes": saved["result"]["episodes"], "train_wall_s": round(train_s, 1),
                         **{k: result[k] for k in ("steps_per_episode", "steps_per_episode_ci95", "distance_error_m",
                                                   "distance_error_m_ci95", "lost_rate")}})
        write_json_atomic(results_path, {"episodes": c.episodes, "timesteps": c.timesteps, "results": results})
        write_text_atomic(c.out / "results.md", to_markdown(results, c))
        info(to_markdown(results, c))
    return 0


def to_markdown(results: list[dict], c: CompareConfig) -> str:
    lines = [f"Protocols compared: {c.timesteps} training env steps per run, {c.episodes} setup-1 evaluation "
             "episodes per run (mean ± 95 % CI).", "",
             "| action type | reward | protocol | seed | gamma | training episodes | steps / episode | "
             "distance error (m) | lost rate | training time (s) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r['action_type']} | {r['reward']} | {r['protocol']} | {r['seed']} | {r['gamma']} | "
                     f"{r['training_episodes']} | {r['steps_per_episode']:.0f} ± {r['steps_per_episode_ci95']:.0f} | "
                     f"{r['distance_error_m']:.3f} ± {r['distance_error_m_ci95']:.3f} | {r['lost_rate']:.2f} | "
                     f"{r['train_wall_s']:.0f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())

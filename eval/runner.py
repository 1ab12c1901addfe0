"""Run trackers against target setups on fixed seeds, in one or several processes.

A tracker is named by a spec:

* a folder written by ``python -m train`` / ``python -m train.ship`` (``model.zip`` +
  ``config.json``), or a ``model.zip`` beside its ``config.json``: the learned tracker,
  in the env configuration it was trained with (action type, reward, frame stacking);
* ``"random"``, ``"privileged"`` or ``"passive"``: the baselines of :mod:`eval.baselines`,
  with ``action_type`` chosen by the caller.

Episode ``i`` uses seed ``seed_start + i`` for the env and the tracker, whatever the
number of processes: seeds are dealt out to workers and the results put back in seed
order, so the aggregate does not depend on ``processes``. Workers are started with
``spawn`` (a forked child of a process that already rendered would hang in Vulkan).
"""

from __future__ import annotations

import json
import multiprocessing
from pathlib import Path

from .metrics import EpisodeRecorder, aggregate

EVAL_SEED_START = 1_000_000  # evaluation seeds: disjoint from training (0, 1, ...) and validation
VALIDATION_SEED_START = 500_000  # the gamma sweep's validation seeds
BASELINES = ("random", "privileged", "passive")


def tracker_env_kwargs(spec: str, action_type: str = "discrete") -> tuple[dict, int]:
    """Env keyword arguments and frame stack a tracker needs."""
    if spec in BASELINES:
        return {"action_type": action_type}, 1
    config_path = _model_path(spec).parent / "config.json"
    train = json.loads(config_path.read_text())["train"]
    kwargs = {"action_type": train["action_type"], "reward": train["reward"], **train.get("env_overrides", {})}
    return kwargs, int(train.get("frame_stack", 1))


def _model_path(spec: str) -> Path:
    path = Path(spec)
    model = path / "model.zip" if path.is_dir() else path
    if not model.is_file() or not (model.parent / "config.json").is_file():
        raise FileNotFoundError(
            f"tracker {spec!r} is neither a baseline {BASELINES} nor a folder/model.zip with a config.json "
            "beside it (as written by python -m train or python -m train.ship)"
        )
    return model


class _LearnedTracker:
    uses_info = False

    def __init__(self, spec: str) -> None:
        from train.ppo import TrackerPPO

        self.model = TrackerPPO.load(_model_path(spec), device="cpu")

    def reset(self, seed=None) -> None:
        pass

    def act(self, observation):
        action, _ = self.model.predict(observation, deterministic=True)
        return action


def make_tracker(spec: str, env):
    """The tracker policy of ``spec`` for ``env`` (a tracker-only ParallelEnv)."""
    from .baselines import PassiveTracker, PrivilegedBaseline, RandomTracker

    config = env.unwrapped.config
    if spec == "random":
        return RandomTracker(env.action_space("tracker_0"))
    if spec == "privileged":
        return PrivilegedBaseline(config)
    if spec == "passive":
        return PassiveTracker(config)
    return _LearnedTracker(spec)


def run_episodes(tracker: str, setup: str, seeds: list[int], action_type: str = "discrete",
                 env_overrides: dict | None = None) -> list[dict]:
    """Per-episode metrics of ``tracker`` on ``setup``, one episode per seed."""
    from train.envs import make_tracker_parallel_env

    kwargs, frame_stack = tracker_env_kwargs(tracker, action_type)
    kwargs.update(env_overrides or {})
    env = make_tracker_parallel_env(setup, kwargs, frame_stack)
    policy = make_tracker(tracker, env)
    max_cycles = env.unwrapped.config.max_cycles
    episodes = []
    for seed in seeds:
        observations, infos = env.reset(seed=seed)
        policy.reset(seed)
        recorder = EpisodeRecorder()
        while env.agents:
            obs, info = observations["tracker_0"], infos["tracker_0"]
            action = policy.act(obs, info) if policy.uses_info else policy.act(obs)
            observations, rewards, terminations, _, infos = env.step({"tracker_0": action})
            recorder.record(infos["tracker_0"], rewards["tracker_0"], terminations["tracker_0"])
        episodes.append({"seed": seed, **recorder.metrics(max_cycles)})
    env.close()
    return episodes


def _worker(args) -> list[dict]:
    return run_episodes(*args)


def evaluate(tracker: str, setup: str, episodes: int = 100, seed_start: int = EVAL_SEED_START,
             processes: int = 1, action_type: str = "discrete", env_overrides: dict | None = None,
             progress: bool = False) -> dict:
    """Aggregate metrics (with 95 % CIs) and the per-episode list, independent of ``processes``."""
    seeds = [seed_start + i for i in range(episodes)]
    if processes <= 1:
        per_episode = run_episodes(tracker, setup, seeds, action_type, env_overrides)
    else:
        chunks = [seeds[i::processes] for i in range(processes) if seeds[i::processes]]
        context = multiprocessing.get_context("spawn")
        with context.Pool(len(chunks)) as pool:
            parts = pool.map(_worker, [(tracker, setup, c, action_type, env_overrides) for c in chunks])
        per_episode = sorted((e for part in parts for e in part), key=lambda e: e["seed"])
    return {"tracker": tracker, "setup": setup, "seed_start": seed_start, **aggregate(per_episode),
            "per_episode": per_episode}

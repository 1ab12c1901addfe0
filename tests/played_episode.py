"""Helper for the dataset tests: an episode as :class:`eval.runner.EpisodeRunner` plays it,
the reference a recorded episode is compared with."""

from __future__ import annotations

import numpy as np

from eval.record import NO_BOX
from eval.runner import EpisodeRunner


def played_episode(setup: str, steps: int, seed: int, tracker: str = "privileged") -> dict:
    """The episode of ``seed`` (``max_cycles = steps``): its frames, actions, target boxes and infos."""
    runner = EpisodeRunner(tracker, setup, env_overrides={"max_cycles": steps})
    try:
        frames, boxes, infos, actions = [], [], [], []
        act = runner.policy.act
        runner.policy.act = lambda *args: actions.append(act(*args)) or actions[-1]

        def on_step(env, observation, info):
            frames.append(np.array(observation))
            box = env.unwrapped.target_bbox_px()
            boxes.append(NO_BOX if box is None else box)
            infos.append(info)

        runner.run(seed, on_step=on_step)
    finally:
        runner.close()
    return {"frames": np.stack(frames), "boxes": np.array(boxes), "infos": infos, "actions": np.array(actions)}

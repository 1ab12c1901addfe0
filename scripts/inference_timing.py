"""Milliseconds per deterministic action of a shipped tracker: SB3's float32 ``predict``
against the float64 :class:`pz_activetrack.policies.portable_inference.PortableActor`, on one
thread, over frames of a real episode (docs/evaluation.md).

    python scripts/inference_timing.py [TRACKER] [--frames N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from pz_activetrack.envs import setups
from pz_activetrack.policies.portable_inference import PortableActor
from pz_activetrack.tools import home
from train.ppo import TrackerPPO


def frames(count: int) -> list[np.ndarray]:
    env = setups.make_env("setup1", action_type="discrete")
    obs, _ = env.reset(seed=0)
    out = [obs["tracker_0"]]
    while len(out) < count:
        obs, *_ = env.step({"tracker_0": 12})
        if not env.agents:
            obs, _ = env.reset(seed=len(out))
        out.append(obs["tracker_0"])
    env.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tracker", nargs="?", default="setup1_continuous_hint")
    parser.add_argument("--frames", type=int, default=300)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model = TrackerPPO.load(home.resolve_tracker(args.tracker) + "/model.zip", device="cpu")
    actor = PortableActor(model.policy)
    images = frames(args.frames)
    for name, act in [("float32 predict", lambda o: model.predict(o, deterministic=True)),
                      ("float64 portable", actor.act)] * 2:
        start = time.perf_counter()
        for image in images:
            act(image)
        print(f"{name}: {(time.perf_counter() - start) / len(images) * 1e3:.3f} ms per action")


if __name__ == "__main__":
    main()

"""Pictures of every setup: what the tracker sees and the scene from above.

    python scripts/level_pictures.py --out docs/assets/levels

For each setup, one seeded episode with the privileged tracker (which keeps the target in
view), after ``--steps`` steps: ``<setup>_view.png`` (tracker_0's 64 x 64 camera image,
enlarged 4x with nearest neighbour) and ``<setup>_overview.png`` (the env's top-down
``rgb_array`` frame with the tracker's view inset).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import imageio.v2 as imageio
import numpy as np

from pz_activetrack.envs import setups
from pz_activetrack.policies.controllers import PrivilegedTracker

VIEW_SCALE = 4


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/assets/levels"))
    parser.add_argument("--setups", nargs="+", default=list(setups.SETUPS))
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--steps", type=int, default=60)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.setups:
        env = setups.make_env(name, render_mode="rgb_array", action_type="continuous", render_size_px=360)
        controllers = {t: PrivilegedTracker(env.unwrapped.config) for t in env.possible_agents}
        observations, infos = env.reset(seed=args.seed)
        for _ in range(args.steps):
            if "tracker_0" not in env.agents:
                break
            observations, _, _, _, infos = env.step({t: controllers[t].act(infos[t]) for t in env.agents})
        view = observations["tracker_0"]
        imageio.imwrite(args.out / f"{name}_view.png", np.repeat(np.repeat(view, VIEW_SCALE, 0), VIEW_SCALE, 1))
        imageio.imwrite(args.out / f"{name}_overview.png", env.render())
        env.close()
        print(f"{name}: {args.out / name}_view.png, _overview.png")


if __name__ == "__main__":
    main()

"""Check a ``python -m train.rllib`` run: its exports act exactly as RLlib's own modules.

    .venv-compat/rllib/bin/python scripts/compat_rllib_export.py RUN_FOLDER [--init TRACKER]

For tracker and target: the module restored from ``RUN/checkpoint`` (``RLModule.from_checkpoint``,
Ray) and the export loaded with torch alone (``pz_activetrack.policies.torch_policy``) get the same
observations, from the env; their action-distribution inputs must agree, and the export's
deterministic action must be RLlib's (the distribution's deterministic sample, unsquashed to
the action space as RLlib's env runners do). Also: progress.csv has one row per iteration.
With ``--init TRACKER`` (a run trained with ``--init-tracker TRACKER`` at a learning rate too
small to move it): the exported tracker has TRACKER's weights, converted from SB3.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.rl_module import RLModule
from ray.rllib.utils.spaces.space_utils import unsquash_action

from pz_activetrack.envs import setups
from pz_activetrack.policies.torch_policy import load_network, network_from_sb3_model, read_config
from pz_activetrack.sim.scene import TARGET, TRACKER
from pz_activetrack.tools import home


def check(run: Path, init: str | None = None) -> None:
    rows = list(csv.DictReader((run / "progress.csv").open()))
    assert [int(r["iteration"]) for r in rows] == list(range(1, len(rows) + 1)), "progress.csv rows"
    for policy, agent in (("tracker", TRACKER), ("target", TARGET)):
        export = run / "export" / f"{run.name}_{policy}"
        config = read_config(export)
        module = RLModule.from_checkpoint(run / "checkpoint" / "learner_group" / "learner" / "rl_module" / policy)
        network = load_network(export)
        env = setups.make_parallel_env(config["setup"], **{k: config["env"][k] for k in (
            "action_type", "reward", "image_dtype", "image_layout", "target_max_wheel_fraction", "max_cycles",
            "target_observation")})
        if policy == "target":
            assert config["target_env"].get("target_observation") in (None, config["env"]["target_observation"])
        if policy == "tracker" and init is not None:
            start = network_from_sb3_model(home.resolve_tracker(init), network.spec)
            for key, value in start.state_dict().items():
                torch.testing.assert_close(network.state_dict()[key], value, rtol=0, atol=1e-6)
            print(f"tracker: starts from {init}'s weights")
        observations = []
        obs, _ = env.reset(seed=3)
        for _ in range(8):
            observations.append(obs[agent])
            actions = {a: env.action_space(a).sample() for a in env.agents}
            obs, *_ = env.step(actions)
            if not env.agents:
                obs, _ = env.reset()
        batch = torch.as_tensor(np.stack(observations))
        space = env.action_space(agent)
        env.close()
        with torch.no_grad():
            ours = network(batch)
            theirs = module.forward_inference({Columns.OBS: batch})[Columns.ACTION_DIST_INPUTS]
            torch.testing.assert_close(ours, theirs, rtol=1e-5, atol=1e-6)
            dist = module.get_inference_action_dist_cls().from_logits(theirs).to_deterministic()
            rllib_actions = [unsquash_action(a, space) for a in dist.sample().numpy()]
            export_actions = network.deterministic_action(batch).numpy()
        np.testing.assert_allclose(np.asarray(rllib_actions, np.float64), export_actions, rtol=1e-5, atol=1e-6)
        print(f"{policy}: export == RLlib module ({len(observations)} observations; iteration "
              f"{config['iteration']}, {config['env_steps']} env steps)")


if __name__ == "__main__":
    args = sys.argv[1:]
    check(Path(args[0]), args[args.index("--init") + 1] if "--init" in args else None)

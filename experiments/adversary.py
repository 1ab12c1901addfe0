"""Learned adversarial targets and trackers hardened against them (AD-VAT style).

    python -m experiments.adversary --tracker setup1_discrete_td --rounds 2 --out runs/adversary

Alternating rounds, each saved under ``OUT/round_<r>/``:

1. ``target/``: a target policy (SB3 PPO, MLP on the target's 15-vector observation)
   trained against the *frozen* current tracker, which the agent wrapper drives
   (``PolicyAgentWrapper(env, "tracker_0", SB3Policy(tracker))`` -> SuperSuit -> SB3,
   the same pipeline as the trackers'). Round 1 starts from scratch, later rounds
   continue the previous target.
2. ``tracker/``: the tracker trained against a mix of that frozen target, the earlier
   rounds' targets and the scripted targets (``scripted_mix``; ``TrainConfig.target =
   "mix:..."``: one drawn per episode), so that it resists the adversaries without
   forgetting the level's own targets: fine-tuned from the round's tracker (``tracker_init="continue"``,
   ``TrainConfig.init_from``) or trained anew with its configuration
   (``tracker_init="scratch"``; docs/adversarial.md compares the two).

The target's game (:class:`AdversaryConfig`, env settings in ``target_env``):

* **Same speed limit as the scripted targets**: its actions are wheel speeds in
  ``Box(-0.6, 0.6)`` (``EnvConfig.target_max_wheel_fraction``), the scripted targets'
  top speed; an e-puck at full speed could never be caught by one of its own kind.
* **Zero-sum** with the tracker: each step the target earns what a negative-error
  tracker loses, ``e_d + e_a`` (``zero_sum_with="negative"``). The TD reward the TD
  trackers learn from sums to ``e(T) - e(0)`` over an episode, so zero-sum with it
  (``zero_sum_with="tracker"``) leaves the target almost nothing to learn from ...
* ... minus ``tracked_step_penalty`` = 0.5 per step it is still tracked. The errors
  alone are a small positive stream, so ending the episode would only cost the target
  income and it would never try to; with the penalty each tracked step costs about
  0.5, and a loss at step t saves about 0.5 (1000 - t) ...
* ... made *partially* zero-sum, after AD-VAT (Zhong et al., "AD-VAT: An Asymmetric
  Dueling mechanism for learning Visual Active Tracking", ICLR 2019), whose target is
  penalised outside the tracker's observable range so that it learns to exploit the
  tracker rather than to run away: here a bonus ``lost_bonus`` when the tracker loses
  it while it is within ``near_distance_m`` (0.6 m, three safe distances: a loss by
  turning, reversing or dodging, not by distance); a loss farther away costs the
  penalty of all the steps left, so hiding by distance earns nothing; 1 per metre and
  step beyond that distance, and 1 per metre and step beyond 1 m from its start (no
  running off across the arena).

What each choice did in training is in docs/adversarial.md. Every round's
``config.json`` records the adversary settings, the env settings, the
tracker it played against and the package versions and commit.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import torch as th
import tyro
from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure

from pz_activetrack.envs import setups
from pz_activetrack.envs.wrappers import PolicyAgentWrapper
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.policies.sb3 import SB3Policy
from pz_activetrack.sim.scene import TARGET, TRACKER
from pz_activetrack.tools import home
from pz_activetrack.tools.atomic import write_json_atomic
from pz_activetrack.tools.cli import OutputOptions, check_writable, info, parse, removed_if_unused, run_main
from pz_activetrack.tools.runs import git_commit, model_path, package_versions, save_model_atomic, train_config
from scripted_targets import DEFAULT_SPEED_RANGE
from train.config import SetupName, TrainConfig
from train.envs import supersuit_vec_env
from train.plots import plot_learning_curve
from train.run import TrainingMonitor, resolve_device, seed_everything, train

from .ship import ship_run

PROG = "python -m experiments.adversary"
TRACKER_INITS = ("continue", "scratch")


@dataclass(frozen=True)
class AdversaryConfig:
    """The duel: who plays, for how long, and the target's game and learner."""

    tracker: str = "setup1_discrete_td"  # the tracker of round 1 (a run folder or a shipped tracker's name)
    rounds: int = 2
    setup: SetupName = "setup1"  # the world the duel is played in (empty arena)
    target_timesteps: int = 50_000  # per round (an MLP on 15 numbers: fast, no CNN to train)
    tracker_timesteps: int = 20_000  # per round, on top of the shipped tracker's 30k
    seed: int = 0
    # the target's game (see module docstring)
    target_max_wheel_fraction: float = DEFAULT_SPEED_RANGE[1]  # the scripted targets' top speed
    zero_sum_with: str = "negative"  # dense: the target earns the tracker's errors e_d + e_a
    tracked_step_penalty: float = 0.5  # per step still tracked: losing the tracker pays off
    lost_bonus: float = 1.0
    far_penalty_per_m: float = 1.0
    near_distance_m: float = 0.6
    region_penalty_per_m: float = 1.0
    region_radius_m: float = 1.0
    touch_penalty: float = 0.0
    """per step touching the tracker: no pushing it, no pinning itself against its camera"""
    hidden_reward: float = 0.0
    """per step, times the blocked or out-of-view share of the tracker's sight lines to the target"""
    scan_rays: int = 0
    """rays of the target's scan of obstacles, walls and robots (EnvConfig.target_observation; 0: none)"""
    scan_range_m: float = 1.0
    """reach of each scan ray (m)"""
    tracker_view: bool = False
    """the target also observes the tracker's view of it (pixel share, visible fraction)"""
    # the target's PPO (SB3 defaults except n_steps = one episode, like the trackers')
    target_gamma: float = 0.99
    target_lr: float = 3e-4
    target_n_steps: int = 1000
    target_batch_size: int = 100  # divides n_steps (SB3 warns otherwise)
    target_n_epochs: int = 10
    target_ent_coef: float = 0.0
    # gSDE (state-dependent exploration, resampled once per rollout = once per episode):
    # temporally coherent exploration. Independent Gaussian noise per step averages out
    # to jitter in place, which never tries the steady manoeuvres (e.g. reversing into
    # the tracker) that hurt trackers most.
    target_use_sde: bool = True
    target_log_std_init: float = -0.5
    # the scripted targets mixed with the adversary when hardening the tracker
    scripted_mix: tuple[str, ...] = ("constant", "switching")
    # "continue": fine-tune the round's tracker (TrainConfig.init_from); "scratch": train a
    # new tracker of the same configuration on the mix, with the tracker_timesteps budget
    tracker_init: Literal[TRACKER_INITS] = "continue"  # type: ignore[valid-type]
    torch_threads: int = 1
    checkpoint_every_steps: int = 5000
    device: str = "auto"

    def __post_init__(self) -> None:
        if self.rounds < 1 or self.target_timesteps < 1 or self.tracker_timesteps < 0:
            raise ConfigError("rounds and target_timesteps must be >= 1, tracker_timesteps >= 0")
        if self.tracker_init not in TRACKER_INITS:
            raise ConfigError(f"tracker_init must be one of {TRACKER_INITS}, got {self.tracker_init!r}")
        object.__setattr__(self, "scripted_mix", tuple(self.scripted_mix))

    def target_env(self) -> dict[str, Any]:
        """EnvConfig settings of the duel (the target's speed limit and reward shaping)."""
        return {
            "target_max_wheel_fraction": self.target_max_wheel_fraction,
            "target_reward": {"zero_sum_with": self.zero_sum_with, "tracked_step_penalty": self.tracked_step_penalty,
                              "lost_bonus": self.lost_bonus,
                              "far_penalty_per_m": self.far_penalty_per_m,
                              "near_distance_m": self.near_distance_m,
                              "region_penalty_per_m": self.region_penalty_per_m,
                              "region_radius_m": self.region_radius_m,
                              "touch_penalty": self.touch_penalty, "hidden_reward": self.hidden_reward},
            "target_observation": {"scan_rays": self.scan_rays, "scan_range_m": self.scan_range_m,
                                   "tracker_view": self.tracker_view},
        }


# The target's game in the cluttered worlds (crowd_train, obstacles): AdversaryConfig fields
# over its defaults. A loss within 1 m counts as the target's (hidden behind an obstacle or
# among look-alikes, not outrun: at 0.6 of the wheel limit it cannot outrun the tracker);
# it may roam the 1.5 m disc the obstacles fill; every step touching the tracker costs more
# than a tracked step, so pushing the tracker or pinning itself to its camera never pays;
# half-hidden steps earn up to 0.3, less than a tracked step costs (the dense way to a loss);
# it sees 16 rays of 1 m (obstacles, walls, robots) and the tracker's view of it.
CLUTTER_GAME: dict[str, Any] = {"near_distance_m": 1.0, "region_radius_m": 1.5, "touch_penalty": 1.0,
                                "hidden_reward": 0.3,
                                "scan_rays": 16, "scan_range_m": 1.0, "tracker_view": True}


@dataclass
class _TargetBudget:  # what train.run.TrainingMonitor reads
    timesteps: int
    checkpoint_every_steps: int
    episodes: int = 1
    extra: dict = field(default_factory=dict)


def make_target_vec_env(cfg: AdversaryConfig, tracker: str, seed: int):
    """The target-only SB3 vector env: the frozen ``tracker`` drives ``tracker_0``."""
    train = train_config(tracker)
    if int(train.get("frame_stack", 1)) > 1:
        raise ConfigError(f"{tracker}: adversary training supports trackers without frame stacking")
    kwargs = {"action_type": train["action_type"], "reward": train["reward"], **train.get("env_overrides", {}),
              **cfg.target_env()}
    env = setups.make_parallel_env(cfg.setup, **kwargs)
    policy = SB3Policy(model_path(tracker), device="cpu", observation_space=env.observation_space(TRACKER),
                       action_space=env.action_space(TRACKER))
    env = PolicyAgentWrapper(env, TRACKER, policy)
    assert env.possible_agents == [TARGET]
    return supersuit_vec_env(env, 1, 1, seed)


def train_target(cfg: AdversaryConfig, tracker: str, out: Path, init_from: Path | None = None,
                 seed: int = 0, progress: bool = True) -> Path:
    """Train a target against the frozen ``tracker``; returns ``OUT/model.zip``."""
    out.mkdir(parents=True, exist_ok=True)
    if cfg.torch_threads:
        th.set_num_threads(cfg.torch_threads)
    seed_everything(seed)
    venv = make_target_vec_env(cfg, tracker, seed)
    device = resolve_device(cfg.device)
    if init_from is not None:
        model = PPO.load(init_from, env=venv, device=device)
    else:
        model = PPO("MlpPolicy", venv, learning_rate=cfg.target_lr, n_steps=cfg.target_n_steps,
                    batch_size=cfg.target_batch_size, n_epochs=cfg.target_n_epochs, gamma=cfg.target_gamma,
                    ent_coef=cfg.target_ent_coef, use_sde=cfg.target_use_sde, sde_sample_freq=-1,
                    policy_kwargs={"log_std_init": cfg.target_log_std_init}, device=device, seed=None, verbose=0)
    config = {"adversary": dataclasses.asdict(cfg), "role": "target", "tracker": str(tracker),
              "init_from": str(init_from) if init_from else None, "seed": seed, "target_env": cfg.target_env(),
              "setup": cfg.setup, "versions": package_versions(), "git_commit": git_commit()}
    write_json_atomic(out / "config.json", config)
    model.set_logger(configure(str(out / "tb"), ["tensorboard", "csv"]))
    monitor = TrainingMonitor(_TargetBudget(model.num_timesteps + cfg.target_timesteps, cfg.checkpoint_every_steps),
                              out, progress=progress)
    # a target going on from the previous round keeps counting its steps
    model.learn(total_timesteps=cfg.target_timesteps, callback=monitor, reset_num_timesteps=init_from is None)
    save_model_atomic(model, out / "model.zip")
    venv.close()
    plot_learning_curve(out / "episodes.csv", out / "learning_curve.png", title=f"target vs {Path(tracker).name}")
    return out / "model.zip"


def harden_tracker(cfg: AdversaryConfig, tracker: str, target_models: list[Path], out: Path, seed: int = 0,
                   progress: bool = True) -> Path:
    """Fine-tune ``tracker`` (or, with ``tracker_init="scratch"``, train a new one of its
    configuration) against the mix of ``target_models`` (the newest target and every one
    before it: a tracker that beats only the newest would forget the older ones) and the
    scripted targets."""
    base = train_config(tracker)
    mix = "mix:" + ",".join([*map(str, target_models), *cfg.scripted_mix])
    overrides = {**base.get("env_overrides", {}), "target_max_wheel_fraction": cfg.target_max_wheel_fraction}
    tcfg = TrainConfig.from_dict({**base, "setup": cfg.setup, "timesteps": cfg.tracker_timesteps, "seed": seed,
                                  "env_overrides": overrides, "target": mix,
                                  "init_from": str(model_path(tracker)) if cfg.tracker_init == "continue" else None,
                                  "torch_threads": cfg.torch_threads, "device": cfg.device,
                                  "checkpoint_every_steps": cfg.checkpoint_every_steps})
    return train(tcfg, out, progress=progress)


def _finished_target(folder: Path, tracker: str) -> bool:
    """A target trained to the end (model.zip written last) against this same tracker."""
    if not (folder / "model.zip").exists() or not (folder / "config.json").exists():
        return False
    return json.loads((folder / "config.json").read_text()).get("tracker") == str(tracker)


def run_rounds(cfg: AdversaryConfig, out: str | Path, progress: bool = True) -> dict:
    """All rounds; returns {"rounds": [{"target": ..., "tracker": ...}, ...]} (also OUT/rounds.json)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "adversary_config.json", dataclasses.asdict(cfg))
    tracker, target, rounds = cfg.tracker, None, []
    targets: list[Path] = []  # every round's target so far
    for r in range(1, cfg.rounds + 1):
        folder = out / f"round_{r}"
        if (folder / "target" / "model.zip").exists() and (folder / "tracker" / "model.zip").exists():
            target, tracker = folder / "target" / "model.zip", str(folder / "tracker")  # finished earlier: resume
        else:
            if _finished_target(folder / "target", tracker):  # the target half of the round is done: keep it
                target = folder / "target" / "model.zip"
            else:
                shutil.rmtree(folder / "target", ignore_errors=True)  # an interrupted half starts over
                target = train_target(cfg, tracker, folder / "target", init_from=target, seed=cfg.seed + 1000 * r,
                                      progress=progress)
            shutil.rmtree(folder / "tracker", ignore_errors=True)
            if cfg.tracker_timesteps:
                harden_tracker(cfg, tracker, [*targets, target], folder / "tracker", seed=cfg.seed + 1000 * r + 1,
                               progress=progress)
                tracker = str(folder / "tracker")
        targets.append(target)
        rounds.append({"round": r, "target": str(target), "tracker": tracker})
        write_json_atomic(out / "rounds.json", {"rounds": rounds})
    return {"rounds": rounds}


def ship(rounds: dict, base_tracker: str, target_name: str, tracker_name: str | None, episodes: int = 100,
         round_number: int | None = None) -> None:
    """Copy a round's target (the last by default) to ``targets/TARGET_NAME`` and the
    tracker hardened against it to ``trackers/TRACKER_NAME`` (:func:`experiments.ship.ship_run`,
    which evaluates it)."""
    last = rounds["rounds"][-1 if round_number is None else round_number - 1]
    src, dst = Path(last["target"]).parent, home.writable_home() / "targets" / target_name
    dst.mkdir(parents=True, exist_ok=True)
    for name in ("model.zip", "config.json", "episodes.csv", "learning_curve.png"):
        if (src / name).exists():
            shutil.copyfile(src / name, dst / name)
    if tracker_name and last["tracker"] != base_tracker:  # hardened in the rounds (tracker_timesteps > 0)
        ship_run(Path(last["tracker"]), tracker_name, episodes)


@dataclass(frozen=True)
class AdversaryCommand(OutputOptions):
    """Alternating rounds: train an adversarial target against a frozen tracker, then harden the tracker
    against it (see the module docstring)."""

    config: AdversaryConfig = field(default_factory=AdversaryConfig)
    out: Path = Path("runs/adversary")
    """output folder (finished rounds in it are kept when the command runs again)"""
    ship: tuple[str, str] | None = None
    """TARGET_NAME TRACKER_NAME: afterwards, copy the last target to targets/TARGET_NAME and ship the last
    hardened tracker as trackers/TRACKER_NAME (evaluated on 100 episodes of its setup)"""
    ship_round: int | None = None
    """the adversarial round whose target and tracker are shipped (None: the last round)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.ship_round is not None and not 1 <= self.ship_round <= self.config.rounds:
            raise ConfigError(f"--ship-round must be in 1..{self.config.rounds}, got {self.ship_round}")
        for name in self.ship or ():
            if not name or Path(name).name != name or name[0] == ".":
                raise ConfigError(f"--ship names plain folders under targets/ and trackers/, got {name!r}")

    def checked_config(self) -> AdversaryConfig:
        """The config with a shipped tracker's name resolved, after what can be checked before
        any folder is made: the tracker, the output folder, the home a --ship adds to."""
        cfg = dataclasses.replace(self.config, tracker=home.resolve_tracker(self.config.tracker))
        if int(train_config(cfg.tracker).get("frame_stack", 1)) > 1:
            raise ConfigError(f"{cfg.tracker}: adversary training supports trackers without frame stacking")
        check_writable(self.out)
        if self.ship:
            check_writable(home.writable_home(), flag=home.HOME_ENV)
        return cfg


def main(argv: list[str] | None = None) -> int:
    def body(args: list[str]) -> int:
        command = parse(tyro.conf.OmitArgPrefixes[AdversaryCommand], args, PROG)
        cfg, out = command.checked_config(), command.out
        # rounds that fail before training began (no Vulkan device) leave no folder
        with removed_if_unused(out, used=lambda: any(out.glob("round_*/*/episodes.csv"))):
            result = run_rounds(cfg, out)
        info(json.dumps(result, indent=2))
        if command.ship:
            ship(result, cfg.tracker, *command.ship, round_number=command.ship_round)
        return 0

    return run_main(PROG, body, argv)


if __name__ == "__main__":
    sys.exit(main())

"""The evaluation setups by name, defined in one place: the paper's three (Sec. III) and
a ladder of harder levels that gives the benchmark headroom.

The paper's setups (1000-step episodes [paper], the coloured robots: a red target, a
pale green tracker):

* ``"setup1"``: :class:`ConstantWheels`, random wheel speeds kept for the whole
  episode, in the empty arena. Paper Sec. III, setup 1 ("random movement"): the
  training setup, Tables II and III.
* ``"setup2"``: :class:`SwitchingWheels`, new random speeds every 200 steps, in the
  empty arena. Sec. III, setup 2 ("random movement with velocity changing"), Tables IV
  and V.
* ``"obstacles"``: :class:`ObstacleCourse`, setup 2's speeds plus IR obstacle
  avoidance, among 30 random boxes and cylinders within 1.5 m of the start, a new
  seeded layout per episode (:class:`pz_activetrack.config.ObstacleField`). Sec. III,
  setup 2 with obstacles, Table VI.

The ladder, each level setup 2's target (or the obstacle setup's) among look-alike
robots: ``"lookalike"``, ``"distractors"``, ``"randomized_train"`` /
``"randomized_test"`` and ``"crowd_train"`` / ``"crowd_test"``; each :class:`Setup`
carries its task description, randomisations and success conditions in the style of
ManiSkill3's tasks (:func:`describe`).

>>> env = pz_activetrack.setups.make_env("setup2")              # ParallelEnv, tracker only
>>> env = pz_activetrack.setups.make_parallel_env("crowd_test")  # both agents, the level's world
>>> policy = pz_activetrack.setups.target_policy("setup1")
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..config import ObstacleField
from ..exceptions import ConfigError
from ..policies.targets import SCRIPTED_TARGETS
from ..sim.scene import TARGET
from .env import ActiveTrackingEnv
from .wrappers import PolicyAgentWrapper


@dataclass(frozen=True)
class Setup:
    """A named evaluation setup: a world and the scripted target that drives in it."""

    name: str
    description: str
    paper_reference: str
    target: str  # a name of pz_activetrack.policies.targets.SCRIPTED_TARGETS
    world: dict = field(default_factory=dict)  # WorldConfig overrides
    max_cycles: int = 1000  # [paper] 1000 steps per episode
    env: dict = field(default_factory=dict)  # other EnvConfig overrides (e.g. the team sizes)
    # ManiSkill3-style documentation of the ladder's levels (the paper's setups have
    # their paper_reference instead)
    task: str = ""
    randomizations: str = ""
    success: str = ""


LOOKALIKE = {"robot_appearance": "epuck"}
SUCCESS = ("The tracker keeps the target for all 1000 steps, i.e. at least 8 pixels of the *target* "
           "(not of a distractor) are in its 64 x 64 image at every step; the episode ends (terminated) at the "
           "first step with fewer. Scored by the paper's metrics: steps per episode and mean distance error "
           "|d - 0.2 m|.")


SETUPS: dict[str, Setup] = {
    "setup1": Setup(
        "setup1", "random wheel speeds, constant for the whole episode",
        "Sec. III, setup 1 (random movement); Tables II and III", "constant",
    ),
    "setup2": Setup(
        "setup2", "random wheel speeds, redrawn every 200 steps",
        "Sec. III, setup 2 (random movement with velocity changing); Tables IV and V", "switching",
    ),
    "obstacles": Setup(
        "obstacles", "setup 2 with random static obstacles and IR obstacle avoidance",
        "Sec. III, setup 2 with obstacles; Table VI", "obstacle_course",
        world={"obstacle_field": ObstacleField()},
    ),
    "lookalike": Setup(
        "lookalike", "setup 2 with both robots as real e-pucks", "ours (the paper's Webots world has two e-pucks)",
        "switching", world=LOOKALIKE,
        task="Follow the target e-puck at 0.2 m in the empty arena; target and tracker look alike (white body, "
             "green top PCB, red LEDs), so the target is no longer the only red thing in view.",
        randomizations="The start poses (tracker near the centre, target 0.2 +- 0.02 m ahead, any heading) and the "
                       "target's wheel speeds, redrawn every 200 steps (SwitchingWheels), from reset(seed).",
        success=SUCCESS,
    ),
    "distractors": Setup(
        "distractors", "lookalike with 3 distractor e-pucks wandering near the target", "ours",
        "switching", world={**LOOKALIKE, "distractors": 3},
        task="As lookalike, with three more identical e-pucks (not agents; physical: they collide and occlude) "
             "that wander 0.3-1.0 m around the target (scripted_targets.Wander) and come into view beside, "
             "behind and in front of it: following the wrong one loses the target.",
        randomizations="As lookalike, plus the distractors' start poses (0.4-0.8 m from the target, off the "
                       "tracker-target line) and their switching wheel speeds.",
        success=SUCCESS,
    ),
    **{f"randomized_{split}": Setup(
        f"randomized_{split}", f"lookalike with domain randomisation, {split} split", "ours",
        "switching", world={**LOOKALIKE, "randomization": {"split": split}},
        task="As lookalike, in a world whose look changes every episode.",
        randomizations=f"As lookalike, plus per episode ({split} split of pz_activetrack.randomization): the "
                       "floor texture family, colours and scale, the wall colour, the light's direction, "
                       "intensity and colour and the ambient light, the robots' body tint, the camera's noise, "
                       "blur and JPEG-like compression, and a small camera pose and field-of-view jitter. The "
                       "train and test splits share no texture family and no hue.",
        success=SUCCESS,
    ) for split in ("train", "test")},
    **{f"crowd_{split}": Setup(
        f"crowd_{split}", f"obstacles + 3 distractors + domain randomisation, {split} split", "ours",
        "obstacle_course", world={**LOOKALIKE, "obstacle_field": ObstacleField(), "merge_obstacle_visuals": True,
                                  "distractors": 3, "randomization": {"split": split}},
        task="The hardest level: follow the target e-puck (the obstacle setup's target, which avoids obstacles) "
             "through 30 obstacles that block and hide it, among three look-alike distractors, in a randomised "
             "world.",
        randomizations=f"Everything of obstacles, distractors and randomized_{split}: start poses, the obstacle "
                       "layout, the target's and distractors' wheel speeds and the world's look.",
        success=SUCCESS,
    ) for split in ("train", "test")},
}
TEAMS = {"teams_2v2": (2, 2, "fixed"), "teams_4v2": (4, 2, "coverage"), "teams_4v4": (4, 4, "fixed")}
SETUPS.update({name: Setup(
    name, f"{n} trackers and {m} targets, {assignment} assignment, in setup 2's empty arena", "ours (after MATE)",
    "switching", env={"n_trackers": n, "n_targets": m, "assignment": assignment},
    task=(f"{n} trackers each follow target i mod {m} at 0.2 m, each rewarded on its own pair; a tracker that "
          "loses its target leaves the episode" if assignment == "fixed" else
          f"{n} trackers share the job of keeping {m} targets in view: each target is scored from its "
          "best-placed tracker and the team shares the sum"),
    randomizations="Start poses (targets around the centre, each tracker 0.2 m from its target, facing it) and "
                   "each target's switching wheel speeds, from reset(seed).",
    success=("Every tracker keeps its target for all 1000 steps (at least 8 of its pixels in view each step)."
             if assignment == "fixed" else
             "At every step at least one target has at least 8 pixels in some tracker's view; the episode ends "
             "at the first step without."),
) for name, (n, m, assignment) in TEAMS.items()})
PAPER_SETUPS = ("setup1", "setup2", "obstacles")
LADDER = ("lookalike", "distractors", "randomized_test", "crowd_test")  # the levels a tracker is scored on


def get_setup(name: str) -> Setup:
    if name not in SETUPS:
        raise ConfigError(f"unknown setup {name!r}; choose one of {sorted(SETUPS)}")
    return SETUPS[name]


def describe(name: str) -> str:
    """A setup's documentation (Markdown): for the ladder, its task description,
    randomisations and success conditions."""
    setup = get_setup(name)
    if not setup.task:
        return f"**{setup.name}**: {setup.description} ({setup.paper_reference})."
    return (f"**{setup.name}**: {setup.description}.\n\n* Task description: {setup.task}\n"
            f"* Randomisations: {setup.randomizations}\n* Success conditions: {setup.success}\n")


def target_policy(name: str):
    """A fresh instance of the setup's scripted target policy."""
    return SCRIPTED_TARGETS[get_setup(name).target]()


def env_kwargs(name: str, **overrides: Any) -> dict:
    """Keyword arguments for ``parallel_env`` giving the setup's world and episode length;
    ``overrides`` win (a ``world`` dict is merged with the setup's)."""
    setup = get_setup(name)
    kwargs: dict[str, Any] = {"max_cycles": setup.max_cycles, **setup.env}
    world = dict(setup.world)
    if isinstance(overrides.get("world"), dict):
        world.update(overrides.pop("world"))
    if world and "world" not in overrides:
        kwargs["world"] = world
    kwargs.update(overrides)
    return kwargs


def make_parallel_env(name: str, **overrides: Any) -> ActiveTrackingEnv:
    """Both agents, in the setup's world (drive the target yourself)."""
    return ActiveTrackingEnv(**env_kwargs(name, **overrides))


def make_env(name: str, target_policy_override: Any = None, **overrides: Any) -> PolicyAgentWrapper:
    """The tracker-only ParallelEnv: the setup's world with its target policy (or
    ``target_policy_override``, e.g. an :class:`pz_activetrack.policies.sb3.SB3Policy`) driving
    every target (a fresh instance each; an override drives target_0 and the setup's
    policy the others)."""
    env = make_parallel_env(name, **overrides)
    for target in env.targets:
        policy = (target_policy_override if target_policy_override is not None and target == TARGET
                  else target_policy(name))
        env = PolicyAgentWrapper(env, target, policy)
    return env


def make_tracker_parallel_env(setup: str, env_kwargs: dict, frame_stack: int = 1, target_policy: Any = None):
    """The tracker-only ParallelEnv of a setup (:func:`make_env`: its own target policy, or
    ``target_policy``), with the last ``frame_stack`` images stacked as a learned tracker
    saw them in training: the one env that training and evaluation both build."""
    env = make_env(setup, target_policy_override=target_policy, **env_kwargs)
    if frame_stack > 1:
        # optional dependency: the train extra (SuperSuit), needed by frame-stacked trackers only
        import supersuit as ss

        env = ss.frame_stack_v1(env, frame_stack)
    return env

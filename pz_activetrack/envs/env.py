"""The PettingZoo environment: two e-pucks, a tracker and a target.

| | |
|---|---|
| Import | ``import pz_activetrack; env = pz_activetrack.parallel_env()`` (AEC: ``pz_activetrack.env()``) |
| Actions | tracker: discrete (default) or continuous; target: continuous |
| Parallel API | yes |
| Agents | ``agents = ['tracker_0', 'target_0']`` (teams: ``tracker_0..N-1``, ``target_0..M-1``) |
| Action shape | tracker ``Discrete(25)`` or ``(2,)``; target ``(2,)`` |
| Action values | tracker ``[0, 24]`` or ``[-1, 1]``; target ``[-f, f]``, ``f = target_max_wheel_fraction`` |
| Observation shape | tracker ``(64, 64, 3)``; target ``(15,)`` (+2 per scan ray, +2 with the tracker's view) |
| Observation values | tracker ``[0, 255]`` uint8; target float32 (table below) |
| State shape | ``(6 * robots + 1,)``: ``(13,)`` for one tracker and one target |

## Description

Active visual tracking after "Temporal Difference Rewards for End-to-end Vision-based
Active Robot Tracking using Deep Reinforcement Learning" (see ``shared/paper``), in
SAPIEN instead of Webots. Two GCtronic e-puck robots share a walled 10 m x 10 m arena
with a checkerboard floor. The **tracker** (``tracker_0``, pale green) sees only its
own forward-facing 64 x 64 RGB camera and drives its two wheels to keep the **target**
(``target_0``, red) in view at the safe distance ``s = 0.2 m``. The target is an agent
as well: scripted (``scripted_targets``), learned or adversarial. Both robots are
simulated by PhysX with the two wheel angular velocities as their only control (see
:mod:`pz_activetrack.sim.epuck`). One step is one control period of 32 ms (2 physics
sub-steps of 16 ms).

## Action spaces

* ``tracker_0``, ``action_type="discrete"`` (default): ``Discrete((2k+1)**2)`` with
  ``k = discrete_k`` (default 2, so 25 actions). Action ``a`` sets the left wheel to
  level ``a // (2k+1)`` and the right wheel to level ``a % (2k+1)``; level ``i`` is the
  speed ``(i / k - 1) * max_wheel_speed``, i.e. 2k+1 equally spaced speeds in
  [-6.28, +6.28] rad/s. Integers only (Python or NumPy integers, or a one-element
  integer array); floats are rejected even when whole (3.0), as
  ``gymnasium.spaces.Discrete.contains`` rejects them; so are booleans and
  out-of-range indices.
* ``tracker_0``, ``action_type="continuous"``: ``Box(-1, 1, (2,), float32)``: (left,
  right) wheel speeds as a fraction of 6.28 rad/s.
* ``target_0``: ``Box(-f, f, (2,), float32)``, as the continuous tracker, with
  ``f = target_max_wheel_fraction`` (default 1; 0.6 for learned adversaries).

Box actions must have shape (2,) and be finite. Values outside [-1, 1] are **rejected**
(``InvalidActionError``) unless ``clip_actions=True``, which clips them instead.

## Observation spaces

* ``tracker_0``: the camera image, ``Box(0, 255, (64, 64, 3), uint8)`` (height, width,
  RGB), camera at (0.03, 0, 0.028) m on the body, 0.84 rad horizontal field of view.
  ``image_dtype="float32"`` gives ``Box(0, 1, ..., float32)`` (the same pixels / 255) and
  ``image_layout="chw"`` channels first, ``(3, 64, 64)``, for libraries whose CNNs want
  them.
* ``target_0``: ``Box(low, high, (15,), float32)``, what a target could sense (index
  constants in :mod:`scripted_targets.observation`):

  | index | observation | unit / range |
  |-------|-------------|--------------|
  | 0-1 | the target's own wheel speeds (left, right), last command | fraction of max, [-1, 1] |
  | 2-3 | the tracker's centre in the target's frame (x forward, y left) | m, [-15, 15] |
  | 4-5 | cos, sin of the tracker's heading relative to the target's | [-1, 1] |
  | 6 | step index / max_cycles | [0, 1] |
  | 7-14 | IR proximity ps0..ps7, 1 - distance / 0.07 m to the nearest surface (0: none) | [0, 1] |

  The IR sensors point 10, 45, 90, 150 deg to the right, then 150, 90, 45, 10 deg to
  the left of the heading, like the real robot's ps0..ps7.

  ``target_observation`` (:class:`pz_activetrack.config.TargetObservationConfig`, off by
  default) appends what a target needs to escape in clutter:

  | index | observation | unit / range |
  |-------|-------------|--------------|
  | 15 + 2i | ray i of N = ``scan_rays`` (ray 0 ahead, then every 2 pi / N counter-clockwise): 1 - d / range | [0, 1] |
  | 16 + 2i | 1 if ray i hits a robot (tracker or distractor), else 0 | {0, 1} |
  | 15 + 2N | with ``tracker_view``: log(1 + target pixels) / log(1 + 64 * 64), the tracker's frame | [0, 1] |
  | 16 + 2N | with ``tracker_view``: the tracker's ``target_visible_fraction`` | [0, 1] |

  with d the distance to the first obstacle, wall or robot along the ray, range =
  ``scan_range_m`` (1 m) and 0 when nothing is within range.

## Rewards

From the distance error ``e_d = |d - s|`` (m) and the angular error ``e_a`` (rad,
optical axis vs direction to the target; :mod:`pz_activetrack.envs.tracking_error`), each
turned into a reward term by ``reward`` (:mod:`pz_activetrack.envs.rewards`) and summed:
``r = r_d + r_a``.

* ``"negative"``: ``r_x = -e_x(t)``;
* ``"hint"``: ``1`` if ``e_x < 0.05`` (m, rad), else ``0.5`` if ``e_x`` decreased, else ``-1.2``;
* ``"td"`` (default, the paper's proposal): ``r_x = e_x(t-1) - e_x(t)``.

The tracker receives ``r``; the target receives ``target_reward_scale * r`` (default
-1: zero-sum) plus the shaping of ``target_reward`` (``TargetRewardConfig``: a bonus
when the target is lost nearby, penalties for distance and for leaving its start
region; all zero by default, see ``pz_activetrack.envs.rewards.target_reward``).
``infos[agent]`` holds, for both agents, ``reward_distance`` and ``reward_angle`` (the
tracker's ``r_d``, ``r_a``, which sum to its reward),
``distance_m``, ``bearing_rad`` (signed, + = target to the left), ``distance_error``
(m), ``angle_error`` (rad), ``target_pixels`` (visible target pixels in the tracker's
camera), ``target_visible_fraction`` (the share of sight lines from the camera to the
target's visible width that are in view and unobstructed, :mod:`pz_activetrack.sim.visibility`),
``distractor_pixels`` (pixels of distractor e-pucks in the camera), ``lost_steps``,
``step`` and ``success`` (ManiSkill's convention: True at the step an episode reaches
``max_cycles`` with the target kept, else False). The paper's per-episode min-max normalisation of
the negative and TD rewards belongs to the learner, not to the environment.

## Starting state

The tracker stands within 0.1 m of the arena centre with a uniformly random heading; the
target stands ahead of it, 0.2 +- 0.02 m from the tracker's centre, within +-0.15 rad of
the optical axis (the half field of view is 0.42 rad), with a uniformly random heading.
All drawn from the generator seeded by ``reset(seed=...)``.

## Distractors

``world={"distractors": n}`` adds n e-pucks that are not agents: drawn like the target, physical, and driven by
a scripted policy (``WorldConfig.distractor_policy``, default :class:`scripted_targets.Wander`, which keeps
0.3-1.0 m from the target) that observes the target's observation layout about itself with the target as its
anchor. They start 0.4-0.8 m from the target, off the tracker-target line, with seeds derived from the
episode's.

## Teams

``n_trackers=N`` and ``n_targets=M`` (default 1 and 1, the game above) put N trackers
``tracker_0..tracker_{N-1}`` and M targets ``target_0..target_{M-1}`` in one arena (the
``<group>_<index>`` names TorchRL and BenchMARL group by). Every tracker has its own
camera and the tracker's observation and action spaces; every target has the 15-vector
above, with indices 2-5 describing the **nearest tracker** still in the episode.
``assignment`` (:mod:`pz_activetrack.envs.teams`) decides who follows whom:

* ``"fixed"``: tracker i follows target ``i mod M`` and is rewarded on that pair with
  the paper's reward; it leaves the episode (terminated, removed from ``agents``) when
  it loses that target, and a target leaves when its last follower has left. A target's
  reward is the negation of its followers' mean reward plus its shaping.
* ``"coverage"`` (as in MATE): each target is scored from its best-placed tracker (the
  smallest ``e_d + e_a``); the sum over targets of those reward terms is every
  tracker's (shared) reward and its negation every target's. The episode ends for all
  when no target is visible in any tracker's camera (the lost rule above, for the
  team), or at ``max_cycles``.

Infos per agent: a tracker's describe its own pair and carry its reward terms (``reward_distance +
reward_angle`` = its reward); a target's repeat its first follower's still in the episode and add
``reward_zero_sum + reward_shaping`` = its reward. **Start poses** with teams: target j at the arena centre (M =
1) or on a ring of ``TEAM_RING_M`` (0.5 m) around it, evenly spaced with a random offset and jitter, any
heading; the trackers that follow target j around it at the start distance (0.2 +- 0.02 m), evenly spaced in
angle, each facing it within the bearing jitter, so that no two robots overlap. The named setups ``teams_2v2``
(fixed), ``teams_4v2`` (coverage) and ``teams_4v4`` (fixed) use setup 2's arena and scripted targets.

## Global state

``state()`` / ``state_space``: every robot's position, heading and wheel speeds and
the episode's progress, a float32 vector laid out in :mod:`pz_activetrack.envs.state`.

## Episode end

(One tracker and one target; teams: see above.)

* Termination (both agents): the tracker has lost the target, judged from its own
  camera: fewer than ``lost_min_pixels`` (8) target pixels are visible (counted from
  the target mask the ``minimal`` shader writes into the colour alpha, or from SAPIEN's
  segmentation picture: same count) for ``lost_patience_steps`` (1) consecutive steps, whether the target
  left the field of view, got too far (~1.3 m at 64 x 64) or is hidden behind an
  obstacle.
* Truncation (both agents): ``max_cycles`` (1000) steps.

After either, ``agents`` is empty and ``step`` raises until ``reset`` is called.

## Arguments

``parallel_env(**kwargs)`` / ``env(**kwargs)`` take the fields of
:class:`pz_activetrack.config.EnvConfig` (each documented there, paper defaults
marked), plus ``config=EnvConfig(...)`` as a base. Nested parts take a dataclass or a
dict of overrides::

    pz_activetrack.parallel_env(action_type="continuous", reward="hint",
                                camera={"shader": "default"}, render_mode="rgb_array")

``render_mode="rgb_array"`` returns a top-down frame following the robots with the
tracker's view inset; ``"human"`` opens SAPIEN's viewer (needs a display).

## Version history

* v0: initial release (SAPIEN 3.0, PettingZoo 1.27). Later additions keep v0's defaults
  (same episodes for the same seed): ``target_max_wheel_fraction`` and the target's
  reward shaping ``target_reward`` (both neutral by default),
  ``CameraConfig.target_mask_in_alpha`` (on by default: the same images and pixel
  counts in one readback per step), ``WorldConfig.robot_appearance``, ``distractors``,
  ``randomization`` and ``merge_obstacle_visuals`` (the ladder's levels; off by
  default), ``image_dtype`` / ``image_layout``, ``state()``, teams (``n_trackers``, ``n_targets``,
  ``assignment``), and the infos
  ``target_visible_fraction``, ``distractor_pixels`` and ``success``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from sapien.utils import Viewer

from scripted_targets import observation as target_obs_layout

from ..config import EnvConfig
from ..exceptions import ConfigError, EpisodeStateError
from ..policies.targets import SCRIPTED_TARGETS
from ..rendering.renderer import display_available, get_renderer
from ..sim.scene import TARGET
from ..sim.visibility import target_visible_fraction
from ..sim.world import TrackingWorld
from .actions import decode_actions, target_action_space, tracker_action_space
from .observations import distractor_observation, image_space, target_observation, target_observation_space
from .rewards import RewardTerms, target_reward, target_zero_sum, tracking_reward
from .state import global_state, state_space
from .teams import Assignment
from .tracking_error import angle_error_rad, distance_error_m
from .wrappers import derived_seed


class ActiveTrackingEnv(ParallelEnv):
    """Two-e-puck active tracking as a PettingZoo ``ParallelEnv`` (see module docstring)."""

    metadata = {
        "name": "active_tracking_v0",
        "render_modes": ["rgb_array", "human"],
        "render_fps": 31.25,  # 1 / 32 ms control period
        "is_parallelizable": True,
    }

    def __init__(self, config: EnvConfig | None = None, **kwargs: Any) -> None:
        self.config = EnvConfig.from_kwargs(config, **kwargs)
        self.render_mode = self.config.render_mode
        if self.render_mode == "human" and not display_available():
            raise RuntimeError("render_mode='human' needs a display (DISPLAY or WAYLAND_DISPLAY is not set); "
                               "use render_mode='rgb_array' and write the frames to a video instead")
        self.trackers, self.targets = list(self.config.tracker_names), list(self.config.target_names)
        self.possible_agents = [*self.trackers, *self.targets]
        self.agents: list[str] = []
        image, target_obs = image_space(self.config), target_observation_space(self.config)
        self._observation_spaces = {**{a: image for a in self.trackers}, **{a: target_obs for a in self.targets}}
        tracker_action, target_action = tracker_action_space(self.config), target_action_space(self.config)
        self._action_spaces = {**{a: tracker_action for a in self.trackers},
                               **{a: target_action for a in self.targets}}
        # tracker -> the target it follows; target -> its followers (teams.Assignment)
        self._assignment = Assignment(self.config)
        self._target_start_xy: dict[str, tuple[float, float]] = {}
        self._world = TrackingWorld(self.config)
        self._state_space = state_space(self.config)
        if (policy := self.config.world.distractor_policy) not in SCRIPTED_TARGETS:
            raise ConfigError(f"WorldConfig.distractor_policy must be one of {sorted(SCRIPTED_TARGETS)}, "
                              f"got {policy!r}")
        # the distractors' scripted policies and their last observations (not agents)
        self._distractors = {name: SCRIPTED_TARGETS[policy]() for name in self._world.distractor_names}
        self._distractor_obs: dict[str, np.ndarray] = {}
        self._rng: np.random.Generator | None = None
        self._viewer = None
        self._viewer_scene = None
        self._step = 0
        self._lost_steps: dict[str, int] = {}  # per tracker ("fixed") or one count "team" ("coverage")
        self._errors: dict[str, tuple[float, float]] = {}  # last (e_d, e_a) per tracker, or per target (coverage)
        self._phase = "new"  # "new" (reset needed), "running", "stepping" (between begin/finish), "ended"

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Space:
        return self._observation_spaces[self._known(agent)]

    def action_space(self, agent: str) -> spaces.Space:
        return self._action_spaces[self._known(agent)]

    def _known(self, agent: str) -> str:
        if agent not in self.possible_agents:
            raise KeyError(f"unknown agent {agent!r}; this environment has {self.possible_agents}")
        return agent

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(seed)
        self._world.reset(self._rng)
        self.agents = list(self.possible_agents)
        self._step = 0
        self._phase = "running"
        self._world.request_view()  # the first frame renders while the rest is computed
        pairs = {tracker: self._world.evaluate(tracker, self._assignment.target_of[tracker])
                 for tracker in self.trackers}
        visible = self._visible_fractions(self.trackers)
        for name, policy in self._distractors.items():
            policy.reset(derived_seed(seed, name))
        self._distractor_obs = {name: self._anchored_observation(name) for name in self._distractors}
        self._target_start_xy = {target: self._world.pose(target)[:2] for target in self.targets}
        self._errors = {tracker: self._tracking_errors(geometry) for tracker, geometry in pairs.items()}
        self._lost_steps = {tracker: 0 for tracker in self.trackers}
        if self.config.assignment == "coverage":
            self._errors.update(self._best_errors(pairs)[0])
            self._lost_steps = {"team": 0}
        target_obs = {target: self._target_observation(target, self._nearest_tracker_geometry(target, pairs))
                      for target in self.targets}
        views = self._read_views()
        self._add_tracker_view(target_obs, self.trackers, views, visible)
        observations, infos = {}, {}
        for tracker, geometry in pairs.items():
            observations[tracker] = self._image(views[tracker].image)
            infos[tracker] = self._info(tracker, geometry, views[tracker], visible[tracker], 0.0, 0.0)
        for target in self.targets:
            observations[target] = target_obs[target]
            infos[target] = {**infos[self._assignment.reporter(target)], "reward_zero_sum": 0.0, "reward_shaping": 0.0}
        return observations, infos

    def step(self, actions: dict[str, Any]):
        self.begin_step(actions)
        return self.finish_step()

    # A step in two phases, so that a vector of envs can have all its cameras rendering
    # at once (pz_activetrack.vector.arenas): begin_step moves the robots and asks for the
    # camera frame; finish_step computes the rest while the frame renders, then reads it.
    def begin_step(self, actions: dict[str, Any]) -> None:
        """Validate ``actions``, advance the physics, start rendering the tracker's view."""
        if self._phase == "new":
            raise EpisodeStateError("step() called before reset(); call env.reset(seed=...) first")
        if self._phase == "ended":
            raise EpisodeStateError(
                "step() called after the episode ended (the target was lost or max_cycles "
                "was reached); call env.reset() to start a new episode"
            )
        if self._phase == "stepping":
            raise EpisodeStateError("begin_step() called twice; call finish_step() first")
        wheel_speeds = decode_actions(self.config, self._action_spaces, self.agents, actions)
        for name in self.possible_agents:  # robots of agents that left stand still
            if name not in wheel_speeds:
                wheel_speeds[name] = (0.0, 0.0)
        limit = self.config.epuck.max_wheel_speed_rad_s
        for name, policy in self._distractors.items():
            left, right = (min(max(float(v), -1.0), 1.0) for v in policy.act(self._distractor_obs[name]))
            wheel_speeds[name] = (left * limit, right * limit)
        self._world.step(wheel_speeds)
        self._step += 1
        self._phase = "stepping"
        # The renderer draws the camera frame while finish_step computes the rest.
        self._world.request_view()

    def finish_step(self):
        """The rest of the step begun by :meth:`begin_step`; returns what ``step`` returns."""
        if self._phase != "stepping":
            raise EpisodeStateError("finish_step() called without begin_step()")
        self._phase = "running"
        alive = self.agents
        trackers = [a for a in alive if a in self._assignment.target_of]
        targets = [a for a in alive if a in self._assignment.followers]
        pairs = {tracker: self._world.evaluate(tracker, self._assignment.target_of[tracker]) for tracker in trackers}
        if self.config.assignment == "coverage":
            terms = self._coverage_terms(pairs)
        else:
            terms = {}
            for tracker, geometry in pairs.items():
                errors = self._tracking_errors(geometry)
                terms[tracker] = tracking_reward(self.config, errors[0], errors[1], *self._errors[tracker])
                self._errors[tracker] = errors
        target_obs = {target: self._target_observation(target, self._nearest_tracker_geometry(target, pairs))
                      for target in targets}
        for name in self._distractors:
            self._distractor_obs[name] = self._anchored_observation(name)
        visible = self._visible_fractions(trackers)
        views = self._read_views()
        self._add_tracker_view(target_obs, trackers, views, visible)
        lost = self._lost(trackers, views)
        out_of_time = self._step >= self.config.max_cycles
        rewards = {tracker: float(terms[tracker].total) for tracker in trackers}
        observations = {tracker: self._image(views[tracker].image) for tracker in trackers}
        infos = {tracker: self._info(tracker, pairs[tracker], views[tracker], visible[tracker], terms[tracker].distance,
                                     terms[tracker].angle, success=out_of_time and not lost[tracker])
                 for tracker in trackers}
        terminations = {tracker: lost[tracker] for tracker in trackers}
        no_tracker_left = all(lost.values())
        for target in targets:
            reporter = self._assignment.reporter(target, trackers)
            followers = [t for t in self._assignment.followers[target] if t in trackers]
            # a target leaves with its last follower; one that no tracker follows, with the last tracker
            ended = all(lost[t] for t in followers) if followers else no_tracker_left
            if followers:
                total, zero_sum = self._target_reward(target, float(np.mean([rewards[t] for t in followers])),
                                                      ended, pairs[reporter], self._errors[reporter],
                                                      visible[reporter])
            else:  # no tracker follows it (more targets than trackers): nothing to win or lose
                total = zero_sum = 0.0
            rewards[target] = total
            shaping = total - zero_sum
            observations[target] = target_obs[target]
            infos[target] = {**infos[reporter], "reward_zero_sum": zero_sum, "reward_shaping": shaping}
            terminations[target] = ended
        truncations = {a: out_of_time and not terminations[a] for a in alive}
        self.agents = [a for a in alive if not (terminations[a] or truncations[a])]
        if not self.agents:
            self._phase = "ended"
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def _read_views(self):
        return self._world.read_views()

    def _lost(self, trackers: list[str], views) -> dict[str, bool]:
        """The lost-target rule: per tracker for its own target ("fixed"), or for the team
        when no target is in any tracker's view ("coverage")."""
        need, patience = self.config.lost_min_pixels, self.config.lost_patience_steps
        if self.config.assignment == "coverage":
            covered = any(views[t].target_pixels[j] >= need for t in trackers for j in range(len(self.targets)))
            self._lost_steps["team"] = 0 if covered else self._lost_steps["team"] + 1
            return dict.fromkeys(trackers, self._lost_steps["team"] >= patience)
        lost = {}
        for tracker in trackers:
            pixels = views[tracker].target_pixels[self._assignment.index_of[self._assignment.target_of[tracker]]]
            self._lost_steps[tracker] = self._lost_steps[tracker] + 1 if pixels < need else 0
            lost[tracker] = self._lost_steps[tracker] >= patience
        return lost

    def _image(self, image: np.ndarray) -> np.ndarray:
        """The camera image in the configured observation format (``image_dtype``, ``image_layout``)."""
        if self.config.image_layout == "chw":
            image = np.ascontiguousarray(image.transpose(2, 0, 1))
        if self.config.image_dtype == "float32":
            image = image.astype(np.float32) / np.float32(255.0)
        return image

    # ------------------------------------------------------------------ global state
    @property
    def state_space(self) -> spaces.Box:
        """The global state (:meth:`state`), for centralised critics."""
        return self._state_space

    def state(self) -> np.ndarray:
        """Every robot's planar pose and wheel speeds, float32 (:mod:`pz_activetrack.envs.state`)."""
        if not self._world.built:
            raise EpisodeStateError("state() called before reset(); call env.reset() first")
        return global_state(self._world, self._step, self.config)

    def target_bbox_px(self) -> tuple[int, int, int, int] | None:
        """Ground-truth box ``(x, y, width, height)`` (pixels) of the target in the tracker's
        last camera image, or None when it is not visible: privileged information, e.g.
        to initialise a visual tracker on the first frame (:mod:`eval.baselines`)."""
        return self._world.target_bbox_px()

    # ------------------------------------------------------------------ helpers
    def _tracking_errors(self, geometry) -> tuple[float, float]:
        return (
            distance_error_m(geometry.distance_m, self.config.safe_distance_m),
            angle_error_rad(geometry.bearing_rad),
        )

    def _best_errors(self, pairs: dict) -> tuple[dict[str, tuple[float, float]], dict[str, str]]:
        """Coverage: each target's errors from its best-placed tracker (the smallest
        e_d + e_a among the trackers), and which tracker that is."""
        errors, best = {}, {}
        for target in self.targets:
            scored = []
            for tracker in pairs:
                geometry = pairs[tracker] if self._assignment.target_of[tracker] == target else self._world.evaluate(
                    tracker, target)
                scored.append((sum(self._tracking_errors(geometry)), tracker, self._tracking_errors(geometry)))
            _, best[target], errors[target] = min(scored)
        return errors, best

    def _coverage_terms(self, pairs: dict) -> dict:
        """Coverage: the team's reward terms, the paper's terms of every target from its
        best-placed tracker, summed; every tracker gets them."""
        errors, _ = self._best_errors(pairs)
        distance = angle = 0.0
        for target, now in errors.items():
            terms = tracking_reward(self.config, now[0], now[1], *self._errors[target])
            distance, angle = distance + terms.distance, angle + terms.angle
            self._errors[target] = now
        for tracker, geometry in pairs.items():
            self._errors[tracker] = self._tracking_errors(geometry)
        team = RewardTerms(distance, angle)
        return dict.fromkeys(pairs, team)

    def _nearest_tracker_geometry(self, target: str, pairs: dict):
        """The geometry of ``target`` and the nearest tracker still in the episode (of all
        trackers when none is); ``pairs`` holds each such tracker's pair geometry."""
        geometries = [pairs[t] if t in pairs and self._assignment.target_of[t] == target
                      else self._world.evaluate(t, target) for t in (list(pairs) or self.trackers)]
        return min(geometries, key=lambda g: g.distance_m)

    def _target_reward(self, target: str, tracker_reward: float, lost: bool, geometry,
                       errors: tuple[float, float], visible_fraction: float) -> tuple[float, float]:
        """(reward, its zero-sum part) of a target (:func:`rewards.target_reward`)."""
        offset = 0.0  # the distance from the start only matters with a region penalty
        if self.config.target_reward.region_penalty_per_m:
            x, y = self._world.pose(target)[:2]
            sx, sy = self._target_start_xy[target]
            offset = math.hypot(x - sx, y - sy)
        steps_left = self.config.max_cycles - self._step
        touching = bool(self.config.target_reward.touch_penalty) and any(
            self._world.touching(target, tracker) for tracker in self.trackers)
        total = target_reward(self.config.target_reward, self.config.target_reward_scale, tracker_reward,
                              *errors, lost, geometry.distance_m, offset, steps_left=steps_left, touching=touching,
                              visible_fraction=visible_fraction)
        return total, target_zero_sum(self.config.target_reward, self.config.target_reward_scale, tracker_reward,
                                      *errors)

    def _visible_fractions(self, trackers: list[str]) -> dict[str, float]:
        """``info["target_visible_fraction"]`` of each tracker (:mod:`pz_activetrack.sim.visibility`):
        geometry only, so the steps compute it while the camera frames render."""
        return {tracker: target_visible_fraction(self._world, tracker, self._assignment.target_of[tracker])
                for tracker in trackers}

    def _info(self, tracker: str, geometry, view, visible_fraction: float, reward_distance: float,
              reward_angle: float, success: bool = False) -> dict:
        """The info dict of ``tracker``: the keys and types of
        :data:`pz_activetrack.envs.observations.INFO_FIELDS`."""
        target = self._assignment.target_of[tracker]
        errors = self._tracking_errors(geometry)
        index = self._assignment.index_of[target]
        lost_steps = self._lost_steps.get(tracker, self._lost_steps.get("team", 0))
        return {
            "reward_distance": float(reward_distance),
            "reward_angle": float(reward_angle),
            "distance_m": geometry.distance_m,
            "bearing_rad": geometry.bearing_rad,
            "distance_error": errors[0],
            "angle_error": errors[1],
            "target_pixels": view.target_pixels[index],
            "target_visible_fraction": visible_fraction,
            "distractor_pixels": view.distractor_pixels,
            "lost_steps": lost_steps,
            "step": self._step,
            "success": bool(success),
        }

    def _target_observation(self, target: str, geometry) -> np.ndarray:
        return target_observation(self.config, self._world, self._observation_spaces[target], target, geometry,
                                  self._step)

    def _add_tracker_view(self, target_obs: dict[str, np.ndarray], trackers: list[str], views, visible) -> None:
        """The tracker's view of each target (``TargetObservationConfig.tracker_view``),
        from the frames of this step: known only once they are read."""
        extra = self.config.target_observation
        if not extra.tracker_view:
            return
        height, width = self.config.camera.height_px, self.config.camera.width_px
        where = target_obs_layout.tracker_view_slice(len(self.config.epuck.ir_sensor_angles_rad), extra.scan_rays)
        for target, obs in target_obs.items():
            followers = [t for t in self._assignment.followers[target] if t in trackers]
            if not followers:
                continue
            reporter = self._assignment.reporter(target, trackers)
            pixels = views[reporter].target_pixels[self._assignment.index_of[target]]
            obs[where] = (math.log1p(pixels) / math.log1p(height * width), visible[reporter])

    def _anchored_observation(self, name: str) -> np.ndarray:
        """A distractor's observation (:func:`pz_activetrack.envs.observations.distractor_observation`)."""
        return distractor_observation(self.config, self._world, self._observation_spaces[TARGET].shape, name,
                                      self._step)

    # ------------------------------------------------------------------ rendering
    def render(self, *_ignored):
        """The frame of ``render_mode`` (set at construction). Extra arguments are ignored:
        some libraries (e.g. RLlib's PettingZoo wrapper) pass the render mode again."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called without a render_mode; create the env with "
                "render_mode='rgb_array' or 'human'"
            )
            return None
        if not self._world.built:
            raise EpisodeStateError("render() called before reset(); call env.reset() first")
        if self.render_mode == "rgb_array":
            return self._world.render_overview(self.config.render_size_px)
        if self._viewer is None:
            self._viewer = Viewer(get_renderer())
            self._viewer_scene = None
        if self._viewer_scene is not self._world.scene:  # new scene after an obstacle layout change
            self._viewer.set_scene(self._world.scene)
            self._viewer.set_camera_xyz(-0.6, 0.0, 0.6)
            self._viewer.set_camera_rpy(0.0, -0.7, 0.0)
            self._viewer_scene = self._world.scene
        self._world.scene.update_render()
        self._viewer.render()
        return None

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        self._world.close()
        self.agents = []
        self._phase = "new"

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict:
        """Pickle the configuration and RNG only; the SAPIEN scene is rebuilt lazily at
        the next ``reset`` (SuperSuit's vector envs cloudpickle environments)."""
        state = self.__dict__.copy()
        state["_world"] = TrackingWorld(self.config)
        state["_viewer"] = None
        state["_viewer_scene"] = None
        state["agents"] = []
        state["_phase"] = "new"
        return state

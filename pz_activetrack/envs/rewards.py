"""The paper's three reward functions (Sec. II-B, Eqs. 3-6), in one place.

Each reward is applied to both errors and the two terms are summed (Eq. 3),
``r(t) = r_d(t) + r_a(t)``, where for an error ``e`` (the distance error in metres or
the angular error in radians):

* ``"negative"`` (Eq. 4): ``r = -e(t)``;
* ``"hint"`` (Eq. 5): ``r = c_g`` if ``e(t) < margin``; else ``c_m`` if
  ``e(t) < e(t-1)``; else ``c_p``, with ``c_g = 1``, ``c_m = 0.5``, ``c_p = -1.2`` and
  margin 0.05 (metres for distance; we use 0.05 rad for the angle, the paper gives one
  margin for both);
* ``"td"`` (Eq. 6, the paper's proposal): ``r = e(t-1) - e(t)``.

The target's reward (:func:`target_reward`, ours) is ``target_reward_scale * r`` (zero-sum
by default) plus the optional shaping of :class:`pz_activetrack.config.TargetRewardConfig`.

``e(t-1)`` at the first step of an episode is the error at reset. The paper min-max
normalises the negative and TD rewards per episode *in the learner*; the environment
returns the raw values above (see the training package).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..config import EnvConfig, TargetRewardConfig


@dataclass(frozen=True)
class HintConstants:
    goal: float = 1.0  # c_g [paper]
    move: float = 0.5  # c_m [paper]
    penalty: float = -1.2  # c_p [paper]


def negative_reward(error: float) -> float:
    """Eq. 4: ``-e(t)``."""
    return -error


def hint_reward(error: float, previous_error: float, margin: float, c: HintConstants) -> float:
    """Eq. 5: ``c_g`` within the margin, ``c_m`` if the error decreased, else ``c_p``."""
    if error < margin:
        return c.goal
    if error < previous_error:
        return c.move
    return c.penalty


def td_reward(error: float, previous_error: float) -> float:
    """Eq. 6: ``e(t-1) - e(t)``."""
    return previous_error - error


def error_reward(kind: str, error: float, previous_error: float, margin: float,
                 hint: HintConstants) -> float:
    """The reward term of one error under reward ``kind``."""
    if kind == "negative":
        return negative_reward(error)
    if kind == "hint":
        return hint_reward(error, previous_error, margin, hint)
    if kind == "td":
        return td_reward(error, previous_error)
    raise ValueError(f"unknown reward {kind!r}; expected 'negative', 'hint' or 'td'")


@dataclass(frozen=True)
class RewardTerms:
    distance: float  # r_d
    angle: float  # r_a

    @property
    def total(self) -> float:
        """Eq. 3: ``r = r_d + r_a``."""
        return self.distance + self.angle


def tracking_reward(config: EnvConfig, distance_error_m: float, angle_error_rad: float,
                    previous_distance_error_m: float, previous_angle_error_rad: float) -> RewardTerms:
    """The tracker's reward terms for one step, as configured in ``config``."""
    hint = HintConstants(config.hint_goal_reward, config.hint_move_reward, config.hint_penalty)
    return RewardTerms(
        distance=error_reward(config.reward, distance_error_m, previous_distance_error_m,
                              config.hint_margin_distance_m, hint),
        angle=error_reward(config.reward, angle_error_rad, previous_angle_error_rad,
                           config.hint_margin_angle_rad, hint),
    )


def target_zero_sum(shaping: TargetRewardConfig, scale: float, tracker_reward: float, distance_error_m: float,
                    angle_error_rad: float) -> float:
    """The zero-sum part of :func:`target_reward` (``scale * r``): the rest is shaping."""
    zero_sum = tracker_reward if shaping.zero_sum_with == "tracker" else -(distance_error_m + angle_error_rad)
    return float(scale * zero_sum)


def target_reward(shaping: TargetRewardConfig, scale: float, tracker_reward: float, distance_error_m: float,
                  angle_error_rad: float, lost: bool, distance_m: float, offset_from_start_m: float,
                  steps_left: int = 0, touching: bool = False, visible_fraction: float = 1.0) -> float:
    """The target's reward for one step (ours, AD-VAT's partial zero-sum idea)::

        scale * r                                                 (zero-sum at scale = -1)
        - tracked_step_penalty                                    (each step it is still tracked)
        + lost_bonus                         if the tracker lost it this step and d <= near
        - tracked_step_penalty * steps_left  if it lost it this step and d > near
        - far_penalty_per_m    * max(0, d - near)                 (no hiding by distance)
        - region_penalty_per_m * max(0, |p - p_start| - radius)  (no running away)
        - touch_penalty                      if it touches a tracker   (no pushing)
        + hidden_reward * (1 - v)                                 (out of sight, step by step)

    with ``r`` the tracker's reward, or ``-(e_d + e_a)`` when ``zero_sum_with ==
    "negative"``, ``d`` the tracker-target distance (m), ``p`` the target's position (m)
    ``steps_left`` the steps the episode would still have had (``max_cycles - t``) and ``v``
    the tracker's ``target_visible_fraction`` (the share of sight lines to the target that
    are in view and unobstructed).
    """
    zero_sum = tracker_reward if shaping.zero_sum_with == "tracker" else -(distance_error_m + angle_error_rad)
    reward = scale * zero_sum - shaping.tracked_step_penalty  # = target_zero_sum(...) - penalty
    if lost and distance_m <= shaping.near_distance_m:
        reward += shaping.lost_bonus
    elif lost:
        reward -= shaping.tracked_step_penalty * steps_left
    reward -= shaping.far_penalty_per_m * max(0.0, distance_m - shaping.near_distance_m)
    reward -= shaping.region_penalty_per_m * max(0.0, offset_from_start_m - shaping.region_radius_m)
    if touching:
        reward -= shaping.touch_penalty
    reward += shaping.hidden_reward * (1.0 - visible_fraction)
    return float(reward)

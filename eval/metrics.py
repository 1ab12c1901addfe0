"""Per-episode metrics exactly as the paper defines them, and aggregates with 95 % CIs.

* distance error: the mean over the episode's control steps of ``|d(t) - s|`` (m);
* steps per episode: the number of control steps (max ``max_cycles`` = 1000; fewer
  when the target is lost);

plus the mean angle error (rad), lost (the episode ended by the lost-target rule),
success (it reached ``max_cycles``) and the return (sum of the tracker's rewards).
Aggregates over episodes are means with the half-width of a 95 % confidence interval
(normal approximation, 1.96 standard errors).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats


@dataclass
class EpisodeRecorder:
    """Collects one episode step by step from the tracker's info and reward."""

    distance_errors: list[float] = field(default_factory=list)
    angle_errors: list[float] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    lost: bool = False

    def record(self, info: dict, reward: float, terminated: bool) -> None:
        self.distance_errors.append(float(info["distance_error"]))
        self.angle_errors.append(float(info["angle_error"]))
        self.rewards.append(float(reward))
        self.lost = self.lost or bool(terminated)

    def metrics(self, max_cycles: int) -> dict:
        return episode_metrics(self.distance_errors, self.angle_errors, self.rewards, self.lost, max_cycles)


def episode_metrics(distance_errors, angle_errors, rewards, lost: bool, max_cycles: int) -> dict:
    """The metrics of one episode from its per-step errors (m, rad) and rewards."""
    steps = len(distance_errors)
    if steps == 0 or len(angle_errors) != steps or len(rewards) != steps:
        raise ValueError("an episode needs at least one step and as many angle errors and rewards as distance errors")
    return {
        "steps": steps,
        "distance_error_m": float(np.mean(distance_errors)),
        "angle_error_rad": float(np.mean(angle_errors)),
        "lost": bool(lost),
        "success": bool(not lost and steps >= max_cycles),
        "return": float(np.sum(rewards)),
    }


def mean_ci95(values) -> tuple[float, float | None]:
    """Mean and the half-width of its 95 % confidence interval (None for one value:
    undefined, and written as JSON null)."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        raise ValueError("no values to aggregate")
    if values.size == 1:
        return float(values[0]), None
    return float(values.mean()), float(1.96 * values.std(ddof=1) / math.sqrt(values.size))


def mean_ci95_t(values) -> tuple[float, float | None]:
    """Mean and 95 % CI half-width from Student's t (for a handful of values, e.g. the
    per-seed means of a tracker); None for one value."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        raise ValueError("no values to aggregate")
    if values.size == 1:
        return float(values[0]), None
    quantile = stats.t.ppf(0.975, values.size - 1)  # 1.96, the normal quantile, would understate it
    return float(values.mean()), float(quantile * values.std(ddof=1) / math.sqrt(values.size))


def aggregate(episodes: list[dict]) -> dict:
    """Means and 95 % CIs over episodes: steps per episode, distance and angle error,
    lost rate, success rate, return."""
    out: dict = {"episodes": len(episodes)}
    for key, name in (("steps", "steps_per_episode"), ("distance_error_m", "distance_error_m"),
                      ("angle_error_rad", "angle_error_rad"), ("lost", "lost_rate"),
                      ("success", "success_rate"), ("return", "return")):
        mean, ci = mean_ci95([float(e[key]) for e in episodes])
        out[name], out[name + "_ci95"] = mean, ci
    return out


def wilson_ci95(successes: int, trials: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of a rate ``successes / trials``: inside [0, 1] even
    at a rate of 0 or 1, where the normal approximation collapses to a point or leaves it."""
    if trials < 1 or not 0 <= successes <= trials:
        raise ValueError(f"a rate needs 0 <= successes <= trials and trials >= 1, got {successes} of {trials}")
    interval = stats.binomtest(int(successes), int(trials)).proportion_ci(0.95, method="wilson")
    return float(interval.low), float(interval.high)

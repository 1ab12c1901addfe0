"""Who follows whom with teams of trackers and targets (``EnvConfig.n_trackers``,
``n_targets``, ``assignment``).

* ``"fixed"``: tracker i follows target ``i mod n_targets``, is rewarded on that pair
  alone (the paper's reward) and leaves the episode (PettingZoo termination) when it
  loses that target; a target leaves when all its followers have left, and is paid the
  negation of the mean of its followers' rewards (plus its shaping). A target that no
  tracker follows (more targets than trackers) gets 0 and leaves with the last tracker.
* ``"coverage"`` (MATE-style): every target is scored from its best-placed tracker (the
  smallest ``e_d + e_a``); the paper's reward terms of all targets, summed, are the
  team reward of every tracker, and the negation of it each target's. The episode ends
  for everyone when no target has ``lost_min_pixels`` pixels in any tracker's camera
  for ``lost_patience_steps`` steps, or at ``max_cycles``.

Infos: a tracker's describe its pair (geometry, errors, pixels of its target) and carry
its reward terms (``reward_distance + reward_angle`` = its reward); a target's are those
of its first follower still in the episode, plus ``reward_zero_sum + reward_shaping`` =
its own reward.
"""

from __future__ import annotations


class Assignment:
    """The fixed pairing of a config: tracker -> target, target -> followers."""

    def __init__(self, config) -> None:
        trackers, targets = config.tracker_names, config.target_names
        self.target_of = {t: targets[config.assigned_target(i)] for i, t in enumerate(trackers)}
        self.followers = {g: [t for t in trackers if self.target_of[t] == g] for g in targets}
        self.index_of = {g: j for j, g in enumerate(targets)}
        self._first = trackers[0]

    def reporter(self, target: str, alive: list[str] | None = None) -> str:
        """The tracker whose info a target's info repeats: its first follower still in
        the episode (``alive``), else its first follower, else the first tracker."""
        followers = self.followers[target]
        if alive is not None:
            for tracker in followers:
                if tracker in alive:
                    return tracker
        return followers[0] if followers else (alive[0] if alive else self._first)

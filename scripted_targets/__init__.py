"""Scripted target policies for pz-activetrack, and the policy protocol they share.

A policy drives one agent from that agent's own observation only (no reaching into the
simulator)::

    policy.reset(seed)                # at the start of every episode
    action = policy.act(observation)  # every step

Scripted targets output the target's action: wheel speeds as fractions of the
e-puck's 6.28 rad/s limit, ``np.ndarray`` of shape (2,), float32, in [-1, 1].

* :class:`ConstantWheels`: the paper's setup 1 (speeds drawn per episode);
* :class:`SwitchingWheels`: setup 2 (new speeds every 200 steps);
* :class:`ObstacleCourse`: setup 2 plus IR obstacle avoidance (the obstacle setup);
* :class:`Wander`: a distractor e-puck's policy, which keeps near the target;
* :class:`ObstacleHugger`: an evasive target that hugs obstacles so that they hide it
  (it needs the target's scan, :data:`scripted_targets.escape.TARGET_ENV`).
"""

from .base import Policy
from .distractors import Wander
from .escape import ObstacleHugger
from .obstacle_course import ObstacleCourse
from .wheels import DEFAULT_SPEED_RANGE, ConstantWheels, SwitchingWheels

__all__ = ["DEFAULT_SPEED_RANGE", "ConstantWheels", "ObstacleCourse", "ObstacleHugger", "Policy", "SwitchingWheels",
           "Wander"]

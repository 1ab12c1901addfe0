"""The paper's tracking errors (Sec. II-B, Eq. 2 and Fig. 3), in one place.

* distance error ``e_d(t) = |d(t) - s|`` (metres): ``d`` is the planar centre-to-centre
  distance between the two robots, ``s`` the safe distance (0.2 m in the paper);
* angular error ``e_a(t)`` (radians, in [0, pi]): the paper defines it as the absolute
  angle between "the optimal look-at vector of the camera" and the vector towards the
  target robot (Fig. 3). We read it as the absolute planar angle between the camera's
  optical axis (the tracker's heading) and the direction from the camera to the target's
  centre. It is planar because the camera cannot tilt: a 3-D angle would never reach
  zero (the camera sits 5.5 mm above the target's centre).
"""

from __future__ import annotations

import math


def distance_error_m(distance_m: float, safe_distance_m: float) -> float:
    """``e_d = |d - s|`` in metres (paper Eq. 2)."""
    return abs(distance_m - safe_distance_m)


def angle_error_rad(bearing_rad: float) -> float:
    """``e_a`` in radians: absolute angle between the optical axis and the direction to
    the target, from a signed bearing (wrapped to [-pi, pi) first)."""
    wrapped = (bearing_rad + math.pi) % (2.0 * math.pi) - math.pi
    return abs(wrapped)

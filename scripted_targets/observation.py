"""Layout of the target's observation vector: the contract between the environment and
every target policy, scripted or learned.

It lives with the policy protocol (:mod:`scripted_targets.base`) so that a target
policy needs nothing of the simulator; the environment builds its observations from it.

| slice | entries | unit / range |
|-------|---------|--------------|
| ``WHEELS`` 0-1 | the target's own wheel speeds (left, right), last command | fraction of max, [-1, 1] |
| ``TRACKER_XY`` 2-3 | the tracker's centre in the target's frame (x forward, y left) | m |
| ``RELATIVE_HEADING`` 4-5 | cos, sin of the tracker's heading relative to the target's | [-1, 1] |
| ``PROGRESS`` 6 | step index / max_cycles | [0, 1] |
| ``IR`` 7-14 | IR proximity ps0..ps7: 1 - distance / range to the nearest surface (0: none) | [0, 1] |

Optional parts follow the IR readings (``EnvConfig.target_observation``, off by default):

| slice | entries | unit / range |
|-------|---------|--------------|
| :func:`scan_slice` 15 .. 14+2N | per ray i of N: 1 - d / ``scan_range_m``, then 1 if it hits a robot | [0, 1] |
| :func:`tracker_view_slice` next 2 | log(1 + target pixels) / log(1 + H W), visible fraction | [0, 1] |

with N = ``scan_rays`` (ray 0 straight ahead, then every 2 pi / N counter-clockwise) and
d the distance to the first surface along the ray (proximity 0: nothing within range).

A distractor (an extra e-puck driven by a scripted policy, see
:class:`scripted_targets.Wander`) observes the same layout about itself, with the
*target* in place of the tracker (``ANCHOR_XY`` and ``ANCHOR_HEADING`` name the slices
for both uses: the other robot the agent relates to).

The IR sensors point 10, 45, 90, 150 deg to the right (ps0..ps3), then 150, 90, 45,
10 deg to the left (ps4..ps7) of the heading, like the real e-puck's.
"""

from __future__ import annotations

WHEELS = slice(0, 2)
TRACKER_XY = slice(2, 4)
RELATIVE_HEADING = slice(4, 6)
PROGRESS = 6
IR_START = 7
IR = slice(IR_START, None)  # 8 readings with the default EpuckSpec
ANCHOR_XY = TRACKER_XY  # the tracker for the target, the target for a distractor
ANCHOR_HEADING = RELATIVE_HEADING


SCAN_VALUES_PER_RAY = 2  # (proximity, robot flag)
TRACKER_VIEW_SIZE = 2  # (log pixel share, visible fraction)


def target_observation_size(n_ir_sensors: int, scan_rays: int = 0, tracker_view: bool = False) -> int:
    return IR_START + n_ir_sensors + SCAN_VALUES_PER_RAY * scan_rays + (TRACKER_VIEW_SIZE if tracker_view else 0)


def scan_slice(n_ir_sensors: int, scan_rays: int) -> slice:
    """The scan's entries: ``(proximity, robot)`` of ray ``i`` at ``start + 2i``, ``start + 2i + 1``."""
    start = IR_START + n_ir_sensors
    return slice(start, start + SCAN_VALUES_PER_RAY * scan_rays)


def tracker_view_slice(n_ir_sensors: int, scan_rays: int) -> slice:
    """The tracker's view of the target: (log pixel share, visible fraction)."""
    start = scan_slice(n_ir_sensors, scan_rays).stop
    return slice(start, start + TRACKER_VIEW_SIZE)

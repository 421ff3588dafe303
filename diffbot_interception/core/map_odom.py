"""map -> odom without tf2: from a localization pose and the odometry at its stamp (issue 21 item 9).

Nav2 plans in ``map``; the standing controller tracks in ``odom`` (``ros.odom_frame``).  A
localization node (AMCL's ``amcl_pose``, geometry_msgs/PoseWithCovarianceStamped) says where
the robot's base is in ``map`` at stamp s; the driver's odometry says where it is in ``odom``
at (about) the same stamp.  The two together give the frames' offset, as AMCL itself computes
the map -> odom transform it broadcasts:

    T_map_odom = T_map_base(s) * inverse(T_odom_base(s))

and a path pose p in ``map`` is p_odom = inverse(T_map_odom) * p_map.  Poses are planar
(x [m], y [m], yaw [rad]); an SE(2) transform is such a triple (the child frame's origin and
heading in the parent frame).

:class:`OdomHistory` keeps the last few seconds of odometry so that the pose at the
localization's stamp is interpolated (linear in x, y; the shorter way round in yaw), not the
pose of whenever the message happens to arrive.  No ROS imports: nodes/map_frame.py feeds it.
"""
from __future__ import annotations

import bisect
import math
from collections import deque

import numpy as np

#: [s] odometry kept for matching a localization stamp
HISTORY = 10.0
#: [s] a localization stamp further than this from every odometry sample is not matched
MATCH_TOLERANCE = 0.25


def wrap(angle: float) -> float:
    """``angle`` wrapped to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def compose(a, b) -> tuple:
    """a * b: the pose ``b`` (given in a's child frame) expressed in a's parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap(a[2] + b[2]))


def invert(a) -> tuple:
    """inverse(a): the parent frame's origin and heading in the child frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], wrap(-a[2]))


def map_to_odom(map_base, odom_base) -> tuple:
    """T_map_odom from the base's pose in map and in odom at the same instant."""
    return compose(map_base, invert(odom_base))


def transform_points(transform, points) -> np.ndarray:
    """``points`` (n, 3) (x, y, yaw) in frame B, with ``transform`` = T_A_B: the points in
    frame A (yaw wrapped).  Map -> odom: ``transform`` = T_odom_map = invert(T_map_odom)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    c, s = math.cos(transform[2]), math.sin(transform[2])
    out = np.empty_like(pts)
    out[:, 0] = transform[0] + c * pts[:, 0] - s * pts[:, 1]
    out[:, 1] = transform[1] + s * pts[:, 0] + c * pts[:, 1]
    out[:, 2] = (pts[:, 2] + transform[2] + math.pi) % (2.0 * math.pi) - math.pi
    return out


class OdomHistory:
    """The odometry poses of the last :data:`HISTORY` seconds, by stamp [s]."""

    def __init__(self, keep: float = HISTORY):
        self.keep = float(keep)
        self.t: deque = deque()
        self.poses: deque = deque()

    def add(self, t: float, pose) -> None:
        """A pose (x, y, yaw) at stamp ``t`` [s]; an older stamp than the newest restarts
        the history (a driver that restarted its clock)."""
        if self.t and t < self.t[-1]:
            self.t.clear()
            self.poses.clear()
        self.t.append(float(t))
        self.poses.append(tuple(float(v) for v in pose))
        while self.t[0] < t - self.keep:
            self.t.popleft()
            self.poses.popleft()

    def at(self, t: float, tolerance: float = MATCH_TOLERANCE):
        """The pose at stamp ``t``: interpolated between the samples around it, the nearest
        one within ``tolerance`` [s] outside them, else None."""
        if not self.t:
            return None
        times = list(self.t)
        k = bisect.bisect_left(times, t)
        if k == 0 or k == len(times):
            j = 0 if k == 0 else len(times) - 1
            return self.poses[j] if abs(times[j] - t) <= tolerance else None
        t0, t1 = times[k - 1], times[k]
        if t1 - t0 > 2.0 * tolerance and min(t - t0, t1 - t) > tolerance:
            return None   # a gap in the odometry around t
        a, b = self.poses[k - 1], self.poses[k]
        f = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
        return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]),
                wrap(a[2] + f * wrap(b[2] - a[2])))


class LocalizationFix:
    """The latest map -> odom of a localization pose topic: :meth:`update` with each pose,
    :meth:`transform` when a path in map comes."""

    def __init__(self):
        self.history = OdomHistory()
        self.map_odom = None   # T_map_odom (x, y, yaw)
        self.stamp = None      # [s] the localization stamp it was computed at
        self.unmatched = 0     # localization poses with no odometry at their stamp

    def update(self, t: float, map_base) -> bool:
        """A localization pose (x, y, yaw in map) at stamp ``t`` [s]; False (kept the old
        fix) if no odometry matches its stamp."""
        odom_base = self.history.at(t)
        if odom_base is None:
            self.unmatched += 1
            return False
        self.map_odom, self.stamp = map_to_odom(map_base, odom_base), float(t)
        return True

    def age(self, now: float):
        """[s] since the fix's stamp (None: no fix yet)."""
        return None if self.stamp is None else now - self.stamp

    def to_odom(self, points) -> np.ndarray:
        """``points`` (n, 3) in map, in odom (needs a fix)."""
        return transform_points(invert(self.map_odom), points)

"""What Nav2's path followers share: the path as an array, its pruning, the goal check.

A path is a C-contiguous float64 array ``(n, 3)`` of poses (x [m], y [m], yaw [rad]) in
the odometry frame, densely sampled (Nav2's planners give one pose per costmap cell,
about 0.05 m; :func:`prepare_path` resamples a coarser one).  Each controller keeps the
index of the first pose not yet passed in its state vector (Nav2 erases passed poses
from its copy of the plan; here the index moves instead), so a call costs O(window).

Sources (ros-navigation/navigation2, branch jazzy, commit f4108e5b1c2b):
``nav2_util/geometry_utils.hpp`` (``min_by``, ``first_after_integrated_distance``,
``calculate_path_length``), ``nav2_regulated_pure_pursuit_controller/src/path_handler.cpp``
and ``nav2_graceful_controller/src/path_handler.cpp`` (``transformGlobalPlan``),
``nav2_controller/plugins/simple_goal_checker.cpp`` (the goal check).

One deviation from Nav2, for paths that come back near their start (a closed circle, a
figure-eight, a lap): Nav2 measures the distance to the goal (the path's last pose) in the
plane, so on a closed path the robot is "at the goal" before it has moved.  Here the goal is
near only when it is near along the path too: :func:`goal_distance` is the larger of the
plane distance and the arc length from the follower's path index to the end, and the goal
check latches only once that arc length is within 2 xy_tol (a pose nearer the robot than a
goal within xy_tol lies within 2 xy_tol of that goal).  On an open path that does not
return on itself the two agree where it matters (near the end), as in Nav2.
"""
from __future__ import annotations

import math

import numpy as np

from diffbot_interception.core._jit import kernel
from diffbot_interception.core.angles import wrap_angle

#: status returned beside every command (v, w, status)
FOLLOWING, ROTATING, GOAL_REACHED, NO_VALID_CONTROL = 0, 1, 2, 3


def prepare_path(points, spacing: float = 0.05) -> np.ndarray:
    """A path ``(m, 3)`` for the kernels from ``points`` (n, 2) or (n, 3) [m, m, rad].

    Segments longer than ``spacing`` [m] are split evenly (Nav2's planners give about one
    pose per 0.05 m cell); repeated points are dropped.  Given (n, 2), or (n, 3) whose
    interior yaws are all equal (a planner without orientations, as Nav2's Graceful
    controller's ``validateOrientations`` detects), each yaw points to the next pose and the
    last keeps the last segment's direction.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] not in (2, 3) or p.shape[0] < 2:
        raise ValueError(f'path must be an array (n, 2) or (n, 3) with n >= 2, got shape {p.shape}')
    if not np.all(np.isfinite(p)):
        raise ValueError('path must be finite')
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise ValueError(f'spacing must be > 0 [m], got {spacing!r}')
    keep = np.r_[True, np.hypot(*np.diff(p[:, :2], axis=0).T) > 1e-9]
    p = p[keep]
    if p.shape[0] < 2:
        raise ValueError('path must have two distinct points')
    has_yaw = p.shape[1] == 3 and not np.allclose(p[1:-1, 2], p[1, 2])
    rows = []
    for a, b in zip(p[:-1], p[1:]):
        k = max(1, int(math.ceil(math.hypot(b[0] - a[0], b[1] - a[1]) / spacing - 1e-9)))
        s = np.arange(k)[:, None] / k
        seg = a[None, :] + s * (b - a)[None, :]
        if has_yaw:  # keep the given yaw at the given poses, interpolate between (shortest way)
            seg[:, 2] = a[2] + s[:, 0] * wrap_angle(float(b[2] - a[2]))
        rows.append(seg)
    rows.append(p[-1:])
    out = np.ascontiguousarray(np.vstack(rows)[:, :3] if has_yaw else np.vstack(rows)[:, :2])
    if not has_yaw:
        d = np.diff(out, axis=0)
        yaw = np.arctan2(d[:, 1], d[:, 0])
        out = np.column_stack([out, np.r_[yaw, yaw[-1]]])
    out[:, 2] = (out[:, 2] + math.pi) % (2.0 * math.pi) - math.pi
    return np.ascontiguousarray(out)


@kernel
def first_after_distance(path, i0, dist):
    """Nav2's ``first_after_integrated_distance``: the first index after i0 at which the
    arc length from pose i0 exceeds dist [m]; n if none (exclusive end of a window)."""
    n = path.shape[0]
    d = 0.0
    for i in range(i0, n - 1):
        d += math.hypot(path[i + 1, 0] - path[i, 0], path[i + 1, 1] - path[i, 1])
        if d > dist:
            return i + 1
    return n


@kernel
def closest_index(path, i0, i1, x, y):
    """Nav2's ``min_by`` over poses i0..i1-1 of the distance to (x, y): the last minimum."""
    if i1 <= i0:
        return i1
    best = math.inf
    k = i0
    for i in range(i0, i1):
        d = math.hypot(path[i, 0] - x, path[i, 1] - y)
        if d <= best:
            best = d
            k = i
    return k


@kernel
def window_end(path, i0, x, y, extent):
    """First index from i0 whose pose lies farther than extent [m] from (x, y) (Nav2 drops
    the plan outside the local costmap, of half-size ``extent``); n if none."""
    n = path.shape[0]
    for i in range(i0, n):
        if math.hypot(path[i, 0] - x, path[i, 1] - y) > extent:
            return i
    return n


@kernel
def path_length(path, i0, i1):
    """Arc length [m] of poses i0..i1-1 (Nav2's ``calculate_path_length``)."""
    d = 0.0
    for i in range(i0, i1 - 1):
        d += math.hypot(path[i + 1, 0] - path[i, 0], path[i + 1, 1] - path[i, 1])
    return d


@kernel
def to_robot(path, i, x, y, c, s):
    """Pose i of the path in the robot frame at (x, y) with (cos, sin) of its yaw:
    (x_b [m], y_b [m]); the yaw in that frame is wrap(path[i, 2] - theta)."""
    dx = path[i, 0] - x
    dy = path[i, 1] - y
    return c * dx + s * dy, -s * dx + c * dy


@kernel
def goal_distance(path, i0, x, y):
    """Distance [m] from (x, y) to the goal (the last pose) for the near-goal tests: the
    larger of the plane distance and the arc length from pose i0 to the end (module
    docstring: a closed path's goal is not near at its start)."""
    n = path.shape[0]
    return max(math.hypot(path[n - 1, 0] - x, path[n - 1, 1] - y), path_length(path, max(i0, 0), n))


@kernel
def goal_check(x, y, th, path, xy_tol, yaw_tol, st, slot, i0):
    """Nav2's SimpleGoalChecker (stateful): True once the robot has come within xy_tol [m]
    of the last pose, with the path index i0 within 2 xy_tol of arc length of it (latched
    in ``st[slot]``), and its yaw is within yaw_tol [rad]."""
    n = path.shape[0]
    if st[slot] == 0.0:
        if math.hypot(path[n - 1, 0] - x, path[n - 1, 1] - y) > xy_tol:
            return False
        if first_after_distance(path, max(i0, 0), 2.0 * xy_tol) < n:  # far along the path
            return False
        st[slot] = 1.0
    return abs(wrap_angle(path[n - 1, 2] - th)) <= yaw_tol


@kernel
def step_status(x, y, th, v, w, path, xy_tol, yaw_tol, st, goal_slot, i0):
    """What every follower checks first: NO_VALID_CONTROL for a non-finite pose or velocity
    (a NaN never reaches the state or the wheels), GOAL_REACHED once :func:`goal_check`
    says so, else FOLLOWING."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th) and math.isfinite(v)
            and math.isfinite(w)):
        return NO_VALID_CONTROL
    if goal_check(x, y, th, path, xy_tol, yaw_tol, st, goal_slot, i0):
        return GOAL_REACHED
    return FOLLOWING


@kernel
def step_start(x, y, th, v, w, path, xy_tol, yaw_tol, search_dist, st, goal_slot, index_slot):
    """:func:`step_status`, then (while FOLLOWING) the pose of ``path`` closest to the robot
    within ``search_dist`` [m] of arc length after the last one (kept in ``st[index_slot]``):
    (status, its index; -1 unless FOLLOWING)."""
    start = int(st[index_slot])
    status = step_status(x, y, th, v, w, path, xy_tol, yaw_tol, st, goal_slot, start)
    if status != FOLLOWING:
        return status, -1
    i0 = closest_index(path, start, first_after_distance(path, start, search_dist), x, y)
    st[index_slot] = i0
    return FOLLOWING, i0

"""MPPI's path-follow, path-angle and goal critics, as Nav2 Jazzy's ``nav2_mppi_controller``.

Sources: ros-navigation/navigation2, branch jazzy, commit f4108e5b1c2b,
``nav2_mppi_controller/src/critics/path_follow_critic.cpp``, ``path_angle_critic.cpp``,
``goal_critic.cpp`` and ``include/nav2_mppi_controller/tools/utils.hpp``
(``findPathFurthestReachedPoint``, ``posePointAngle``, ``withinPositionGoalTolerance``).

Every critic adds to the cost of sample b a term ``(w c_b)^p`` (p > 1) or ``w c_b``
(p = 1), weight w, power p.  The critics only need each trajectory's last pose
(x_T, y_T, yaw_T) and its mean distance to the goal, so the rollout keeps those (``summ``
(B, 4) = x_T [m], y_T [m], yaw_T [rad], mean |p_t - goal| [m]) instead of the trajectories.
``path`` is the window (i0..i1-1) of the (n, 3) plan the optimizer sees (Nav2's pruned plan):

- furthest reached index f: for each trajectory in turn, the nearest window pose to its end
  searched from the best index so far; f = the largest of these (Nav2's running max);
- path follow (skipped within ``threshold_to_consider`` of the goal, or a window < 2 poses):
  c_b = |p_T,b - p_k|, k = min(f + ``offset_from_furthest``, last);
- path angle (skipped within its threshold of the goal, or when the robot already faces
  p_k, k = min(f + offset, last), within ``max_angle_to_furthest``):
  c_b = |wrap(atan2(y_k - y_T, x_k - x_T) - yaw_T)| (mode 0; modes 1 and 2 mirror the
  bearing by pi when facing away / against the path's yaw at k);
- goal (only within its ``threshold_to_consider`` of the goal): c_b = mean_t |p_t,b - goal|;
- path align (``PathAlignCritic.enabled``, off by default; Nav2's
  ``path_align_critic.cpp``; skipped within its threshold of the goal or while the furthest
  reached is fewer than ``offset_from_furthest`` poses into the window): over the strided
  points q_1..q_m of the trajectory (every ``trajectory_point_step``-th), match each by
  arc length s_j (summed from q_0) to the window pose whose arc length is nearest
  (Nav2's ``findClosestPathPt``, searched forward among the first f poses) and take
  c_b = mean_j |q_j - p_match| (with ``use_path_orientations``: sqrt(|dq|^2 + dyaw^2)).
  Its check of the costmap's occupancy along the path is left out (no costmap).
"""
from __future__ import annotations

import math

from diffbot_interception.core._jit import kernel
from diffbot_interception.core.angles import wrap_angle
from diffbot_interception.core.followers.mppi_params import S_STRIDED

HALF_PI = 0.5 * math.pi
FORWARD_PREFERENCE, NO_DIRECTIONAL_PREFERENCE, CONSIDER_FEASIBLE_PATH_ORIENTATIONS = 0, 1, 2


@kernel
def critic_term(c, weight, power):
    """Nav2's critic term: (weight c)^power when power > 1, else weight c."""
    if power > 1.0:
        return (weight * c) ** power
    return weight * c


@kernel
def furthest_reached(summ, path, i0, i1):
    """Nav2's ``findPathFurthestReachedPoint`` on window poses i0..i1-1: an index in it."""
    best = i0
    for b in range(summ.shape[0]):
        d_min = math.inf
        k = i0
        for j in range(best, i1):
            dx = path[j, 0] - summ[b, 0]
            dy = path[j, 1] - summ[b, 1]
            d = dx * dx + dy * dy
            if d < d_min:
                d_min = d
                k = j
        if k > best:
            best = k
    return best


@kernel
def pose_point_angle(x, y, th, px, py, mode, path_yaw):
    """Nav2's ``posePointAngle`` [rad]: the robot's heading error toward (px, py)."""
    yaw = math.atan2(py - y, px - x)
    if mode == NO_DIRECTIONAL_PREFERENCE:
        return min(abs(wrap_angle(th - yaw)), abs(wrap_angle(wrap_angle(th + math.pi) - yaw)))
    if mode == CONSIDER_FEASIBLE_PATH_ORIENTATIONS:
        if abs(wrap_angle(path_yaw - yaw)) > HALF_PI:
            yaw = wrap_angle(yaw + math.pi)
    return abs(wrap_angle(th - yaw))


@kernel
def path_follow_cost(xt, yt, px, py, weight, power):
    """Path follow critic of one trajectory ending at (xt, yt), target pose (px, py)."""
    return critic_term(math.hypot(xt - px, yt - py), weight, power)


@kernel
def path_angle_cost(xt, yt, yaw_t, px, py, path_yaw, mode, weight, power):
    """Path angle critic of one trajectory ending at (xt, yt, yaw_t), target (px, py)."""
    bearing = math.atan2(py - yt, px - xt)
    if mode == NO_DIRECTIONAL_PREFERENCE:
        if abs(wrap_angle(bearing - yaw_t)) >= HALF_PI:
            bearing = wrap_angle(bearing + math.pi)
    elif mode == CONSIDER_FEASIBLE_PATH_ORIENTATIONS:
        if abs(wrap_angle(path_yaw - bearing)) >= HALF_PI:
            bearing = wrap_angle(bearing + math.pi)
    return critic_term(abs(wrap_angle(bearing - yaw_t)), weight, power)


@kernel
def goal_cost(mean_dist, weight, power):
    """Goal critic of one trajectory whose mean distance to the goal is mean_dist [m]."""
    return critic_term(mean_dist, weight, power)


@kernel
def closest_path_pt(path, i0, size, dist, init, d_init):
    """Nav2's ``findClosestPathPt`` over window poses i0..i0+size-1: the index (from 0) whose
    arc length from pose i0 is nearest to dist [m], searched forward from init, whose arc
    length is d_init; returns (index, its arc length)."""
    prev = d_init
    d = d_init
    for i in range(init + 1, size):
        d = prev + math.hypot(path[i0 + i, 0] - path[i0 + i - 1, 0], path[i0 + i, 1] - path[i0 + i - 1, 1])
        if d > dist:
            if dist - prev < d - dist:
                return i - 1, prev
            return i, d
        prev = d
    return size - 1, prev


@kernel
def path_align_cost(summ, b, path, i0, size, orientations, weight, power):
    """Path align critic of trajectory b (its strided points in summ[b]) against window
    poses i0..i0+size-1."""
    m = (summ.shape[1] - S_STRIDED) // 3
    total, count, pt, d_pt, dist = 0.0, 0, 0, 0.0, 0.0
    xp, yp = summ[b, S_STRIDED], summ[b, S_STRIDED + 1]
    for j in range(1, m):
        q = S_STRIDED + 3 * j
        xq, yq = summ[b, q], summ[b, q + 1]
        dist += math.hypot(xq - xp, yq - yp)
        xp, yp = xq, yq
        pt, d_pt = closest_path_pt(path, i0, size, dist, pt, d_pt)
        dx, dy = path[i0 + pt, 0] - xq, path[i0 + pt, 1] - yq
        count += 1
        if orientations:
            dyaw = wrap_angle(summ[b, q + 2] - path[i0 + pt, 2])
            total += math.sqrt(dx * dx + dy * dy + dyaw * dyaw)
        else:
            total += math.sqrt(dx * dx + dy * dy)
    return critic_term(total / count if count > 0 else 0.0, weight, power)

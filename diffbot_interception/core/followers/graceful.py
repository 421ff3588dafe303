"""The Graceful controller: Park and Kuipers' smooth control law, as Nav2 Jazzy uses it.

Sources: J. J. Park and B. Kuipers, "A smooth control law for graceful motion of
differential wheeled mobile robots in 2D environment", ICRA 2011, eqs. (1)-(3), (12), (13);
ros-navigation/navigation2, branch jazzy, commit f4108e5b1c2b, package
``nav2_graceful_controller``: ``src/smooth_control_law.cpp`` (``calculateCurvature``,
``calculateRegularVelocity``), ``include/.../ego_polar_coords.hpp``,
``src/graceful_controller.cpp`` (``computeVelocityCommands``, ``rotateToTarget``,
``simulateTrajectory``'s initial rotation), ``src/path_handler.cpp``,
``src/parameter_handler.cpp`` (names and defaults).

Egocentric polar coordinates of a target pose (x_t, y_t, yaw_t) seen from the robot
(x, y, theta), line of sight los = atan2(-(y_t - y), x_t - x):

    r = |p_t - p| [m],  phi = wrap(yaw_t + los) [rad],  delta = wrap(theta + los) [rad]

Curvature (Park and Kuipers (13), with the slow-manifold virtual control
delta* = atan(-k_phi phi)):

    kappa = -1/r [k_delta (delta - atan(-k_phi phi)) + (1 + k_phi / (1 + (k_phi phi)^2)) sin delta]

Speed (their (12)), then Nav2's slowdown near the target and limits:

    v = v_max / (1 + beta |kappa|^lambda),  v = min(v, v_max r / slowdown_radius),
    v = clip(v, v_min, v_max),  w = clip(kappa v, -w_max, w_max),  v = w / kappa (kappa != 0)

Motion target: the farthest pose of the window whose arc length from the robot (|p_0| plus
the path from p_0) is at most ``max_lookahead`` [m]; none (or, farther than
``max_lookahead`` from the goal, one nearer than ``min_lookahead``) gives NO_VALID_CONTROL.
Within ``max_lookahead`` of the goal with ``prefer_final_rotation`` its yaw is the line of
sight.  In-place rotation w = copysign(max(|0.5 a w_max|, ``v_angular_min_in_place``), a)
(``rotation_scaling_factor`` = 0.5) toward the target first (``initial_rotation`` while
|a| >= ``initial_rotation_tolerance``), and toward the goal heading once the window's
length is below ``xy_goal_tolerance`` (latched).  Left out: collision checking (a costmap),
``allow_backward``.  Nav2's SimpleGoalChecker stops it (0, 0, GOAL_REACHED).
"""
from __future__ import annotations

import math

import numpy as np

from diffbot_interception.core._jit import kernel
from diffbot_interception.core.angles import wrap_angle
from diffbot_interception.core.followers.param_table import pack
from diffbot_interception.core.followers.path_follow import (
    FOLLOWING,
    NO_VALID_CONTROL,
    ROTATING,
    path_length,
    step_start,
    to_robot,
    window_end,
)
from diffbot_interception.core.followers.tables import GRACEFUL_TABLE

TABLE = GRACEFUL_TABLE
(K_PHI, K_DELTA, BETA, LAMBDA, V_MIN, V_MAX, W_MAX, W_MIN_IN_PLACE, SLOWDOWN_RADIUS,
 MIN_LOOKAHEAD, MAX_LOOKAHEAD, INITIAL_ROTATION, INITIAL_ROTATION_TOL, PREFER_FINAL_ROTATION,
 ROTATION_SCALING, MAX_SEARCH_DIST, LOCAL_EXTENT, XY_GOAL_TOL, YAW_GOAL_TOL) = range(len(TABLE))
#: the state vector st: first pose not passed, "goal reached" latch (final rotation),
#: "do initial rotation" (1 on a new plan), the goal checker's latch
ST_INDEX, ST_GOAL_REACHED, ST_INITIAL_ROTATION, ST_GOAL_XY, N_STATE = 0, 1, 2, 3, 4


def pack_graceful(overrides=None) -> np.ndarray:
    """The parameter vector ``gp`` (slots above) from Nav2's names; ValueError if bad."""
    gp = pack(TABLE, 'graceful', overrides)
    if gp[V_MIN] > gp[V_MAX] or gp[MIN_LOOKAHEAD] > gp[MAX_LOOKAHEAD]:
        raise ValueError('graceful: need v_linear_min <= v_linear_max and min_lookahead <= max_lookahead')
    return gp


def graceful_state() -> np.ndarray:
    """A fresh state vector (a new plan: Nav2's ``setPlan``)."""
    st = np.zeros(N_STATE)
    st[ST_INITIAL_ROTATION] = 1.0
    return st


@kernel
def ego_polar(xt, yt, yaw_t, x, y, th):
    """Egocentric polar coordinates (r [m], phi [rad], delta [rad]) of a target pose."""
    dx, dy = xt - x, yt - y
    los = math.atan2(-dy, dx)
    return math.hypot(dx, dy), wrap_angle(yaw_t + los), wrap_angle(th + los)


@kernel
def smooth_curvature(r, phi, delta, k_phi, k_delta):
    """kappa [1/m] of Park and Kuipers (13) as Nav2's ``calculateCurvature``."""
    prop = k_delta * (delta - math.atan(-k_phi * phi))
    feedback = (1.0 + k_phi / (1.0 + (k_phi * phi) ** 2)) * math.sin(delta)
    return -1.0 / r * (prop + feedback)


@kernel
def smooth_velocity(r, phi, delta, gp):
    """Nav2's ``calculateRegularVelocity`` (forward): (v [m/s], w [rad/s]) from (r, phi, delta)."""
    kappa = smooth_curvature(r, phi, delta, gp[K_PHI], gp[K_DELTA])
    v = gp[V_MAX] / (1.0 + gp[BETA] * abs(kappa) ** gp[LAMBDA])
    v = min(gp[V_MAX] * (r / gp[SLOWDOWN_RADIUS]), v)
    v = min(max(v, gp[V_MIN]), gp[V_MAX])
    w = min(max(kappa * v, -gp[W_MAX]), gp[W_MAX])
    if kappa != 0.0:
        v = w / kappa
    return v, w


@kernel
def rotate_to_target(angle, gp):
    """Nav2's Graceful ``rotateToTarget``: w [rad/s] toward angle [rad], at least the in-place minimum."""
    w = gp[ROTATION_SCALING] * angle * gp[W_MAX]
    return math.copysign(max(abs(w), gp[W_MIN_IN_PLACE]), w)


@kernel
def motion_target(path, i0, i1, x, y, c, s, gp):
    """(index, arc length [m]) of the farthest window pose within ``max_lookahead`` of arc
    length from the robot (|p_0| plus the path from p_0), or (-1, 0)."""
    bx, by = to_robot(path, i0, x, y, c, s)
    d = math.hypot(bx, by)
    k, dk = -1, 0.0
    for i in range(i0, i1):
        if i > i0:
            d += math.hypot(path[i, 0] - path[i - 1, 0], path[i, 1] - path[i - 1, 1])
        if d > gp[MAX_LOOKAHEAD]:
            break
        k, dk = i, d
    return k, dk


@kernel
def graceful_step(x, y, th, v, w, path, gp, st):
    """One Graceful command from the pose (x [m], y [m], th [rad]) (the measured v, w are
    unused, as in Nav2): (v_c [m/s], w_c [rad/s], status).  ``path`` (n, 3) float64, ``gp``
    from :func:`pack_graceful`, ``st`` from :func:`graceful_state` (updated in place)."""
    if path.shape[0] < 1 or path.shape[1] < 3 or st.shape[0] < N_STATE:
        raise ValueError('path must be (n, 3) with n >= 1 and st a state vector of N_STATE')
    status, i0 = step_start(x, y, th, v, w, path, gp[XY_GOAL_TOL], gp[YAW_GOAL_TOL],
                            gp[MAX_SEARCH_DIST], st, ST_GOAL_XY, ST_INDEX)
    if status != FOLLOWING:
        return 0.0, 0.0, status
    i1 = window_end(path, i0, x, y, gp[LOCAL_EXTENT])
    if i1 <= i0:
        return 0.0, 0.0, NO_VALID_CONTROL
    c, s = math.cos(th), math.sin(th)
    to_goal = path_length(path, i0, i1)
    if to_goal < gp[XY_GOAL_TOL] or st[ST_GOAL_REACHED] != 0.0:
        st[ST_GOAL_REACHED] = 1.0
        return 0.0, rotate_to_target(wrap_angle(path[i1 - 1, 2] - th), gp), ROTATING
    k, dist_k = motion_target(path, i0, i1, x, y, c, s, gp)
    if k < 0:
        return 0.0, 0.0, NO_VALID_CONTROL
    xt, yt = to_robot(path, k, x, y, c, s)
    if math.hypot(xt, yt) < 1e-9:  # the law is singular at r = 0
        return 0.0, 0.0, NO_VALID_CONTROL
    yaw_t = wrap_angle(path[k, 2] - th)
    if to_goal < gp[MAX_LOOKAHEAD]:
        if gp[PREFER_FINAL_ROTATION] != 0.0:
            yaw_t = math.atan2(yt, xt)
    elif dist_k < gp[MIN_LOOKAHEAD]:
        return 0.0, 0.0, NO_VALID_CONTROL
    if st[ST_INITIAL_ROTATION] != 0.0 and gp[INITIAL_ROTATION] != 0.0:
        a = math.atan2(yt, xt)
        if abs(a) >= gp[INITIAL_ROTATION_TOL]:
            return 0.0, rotate_to_target(a, gp), ROTATING
    if abs(math.atan2(yt, xt)) < gp[INITIAL_ROTATION_TOL]:
        st[ST_INITIAL_ROTATION] = 0.0
    r, phi, delta = ego_polar(xt, yt, yaw_t, 0.0, 0.0, 0.0)
    vc, wc = smooth_velocity(r, phi, delta, gp)
    return vc, wc, FOLLOWING

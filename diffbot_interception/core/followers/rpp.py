"""Regulated Pure Pursuit as Nav2 Jazzy's ``nav2_regulated_pure_pursuit_controller``.

Source: ros-navigation/navigation2, branch jazzy, commit f4108e5b1c2b:
``src/regulated_pure_pursuit_controller.cpp`` (``computeVelocityCommands``,
``getLookAheadDistance``, ``getLookAheadPoint``, ``circleSegmentIntersection``,
``calculateCurvature``, ``shouldRotateToPath``, ``shouldRotateToGoalHeading``,
``rotateToHeading``, ``applyConstraints``), ``include/.../regulation_functions.hpp``
(``curvatureConstraint``, ``approachVelocityConstraint``), ``src/path_handler.cpp``
(``transformGlobalPlan``), ``src/parameter_handler.cpp`` (names and defaults).
Paper: S. Macenski, S. Singh, F. Martin, J. Gines, "Regulated Pure Pursuit for Robot Path
Tracking", Autonomous Robots 47, 2023.

Per call, with the robot at the origin of its own frame (x ahead, y left):

1. window: the closest pose within ``max_robot_pose_search_dist`` [m] of arc length from
   the last one (at least two poses kept), up to the first pose farther than
   ``local_extent`` [m] from the robot (Nav2: half the local costmap);
2. lookahead L [m] = ``lookahead_dist``, or clip(|v| ``lookahead_time``, min, max) with
   ``use_velocity_scaled_lookahead_dist``; carrot = the first pose with |p| >= L, or the
   point at distance L on the segment before it (circle-segment intersection), or the
   last pose;
3. curvature kappa = 2 y_c / (x_c^2 + y_c^2) [1/m] (0 if x_c^2 + y_c^2 <= 0.001);
4. rotate in place (v = 0) toward the goal heading once |carrot| < ``xy_goal_tolerance``
   (latched), or toward the carrot if |atan2(y_c, x_c)| > ``rotate_to_heading_min_angle``:
   w = sign(a) ``rotate_to_heading_angular_vel``, clipped to w_meas +- ``max_angular_accel``
   dt and to sqrt(2 ``max_angular_accel`` |a|);
5. else v = ``desired_linear_vel``; if R = 1/|kappa| < r_min = ``regulated_linear_scaling_min_radius``:
   v = v (1 - |R - r_min| / r_min); v = max(v, ``regulated_linear_scaling_min_speed``);
   if the window's length < d_a = ``approach_velocity_scaling_dist``:
   v = min(v, max(v |p_last| / d_a, ``min_approach_linear_velocity``)); v = clip(v, 0,
   desired); w = v kappa.

Left out (say so): the cost-regulated speed, collision checking and cancel deceleration
(they need a costmap), reversing (``allow_reversing`` false) and the goal heading
interpolation after the goal.  Added: Nav2's SimpleGoalChecker (``xy_goal_tolerance``,
``yaw_goal_tolerance``, stateful) stops the robot (0, 0) with status GOAL_REACHED, as the
controller server would.
"""
from __future__ import annotations

import math

import numpy as np

from diffbot_interception.core._jit import kernel
from diffbot_interception.core.angles import wrap_angle
from diffbot_interception.core.followers.param_table import pack, slots
from diffbot_interception.core.followers.path_follow import (
    FOLLOWING,
    NO_VALID_CONTROL,
    ROTATING,
    closest_index,
    first_after_distance,
    path_length,
    step_status,
    to_robot,
    window_end,
)
from diffbot_interception.core.followers.tables import RPP_TABLE

INF = math.inf
TABLE = RPP_TABLE
_S = slots(TABLE)
(DESIRED_LINEAR_VEL, LOOKAHEAD_DIST, MIN_LOOKAHEAD_DIST, MAX_LOOKAHEAD_DIST, LOOKAHEAD_TIME,
 USE_VELOCITY_SCALED_LOOKAHEAD, USE_REGULATED_SCALING, MIN_RADIUS, MIN_SPEED, APPROACH_DIST,
 MIN_APPROACH_VEL, USE_FIXED_CURVATURE_LOOKAHEAD, CURVATURE_LOOKAHEAD_DIST, USE_ROTATE_TO_HEADING,
 ROTATE_MIN_ANGLE, ROTATE_ANGULAR_VEL, MAX_ANGULAR_ACCEL, MAX_SEARCH_DIST, LOCAL_EXTENT,
 XY_GOAL_TOL, YAW_GOAL_TOL) = range(len(TABLE))
assert _S['xy_goal_tolerance'] == XY_GOAL_TOL and _S['desired_linear_vel'] == DESIRED_LINEAR_VEL
#: the state vector st: index of the first pose not passed, RPP's "xy reached" latch, the
#: goal checker's latch
ST_INDEX, ST_XY_REACHED, ST_GOAL_XY, N_STATE = 0, 1, 2, 3


def pack_rpp(overrides=None) -> np.ndarray:
    """The parameter vector ``rp`` (slots above) from Nav2's names; ValueError if bad."""
    return pack(TABLE, 'rpp', overrides)


def rpp_state() -> np.ndarray:
    """A fresh state vector (a new plan: Nav2's ``setPlan`` / ``reset``)."""
    return np.zeros(N_STATE)


@kernel
def circle_segment_intersection(x1, y1, x2, y2, r):
    """Nav2's ``circleSegmentIntersection``: the point of segment p1-p2 at distance r [m]
    from the origin, p1 inside and p2 outside the circle (Wolfram's circle-line formula,
    the root on the side of p2)."""
    dx, dy = x2 - x1, y2 - y1
    dr2 = dx * dx + dy * dy
    d = x1 * y2 - x2 * y1
    sgn = 1.0 if (x2 * x2 + y2 * y2) - (x1 * x1 + y1 * y1) >= 0.0 else -1.0
    root = math.sqrt(max(r * r * dr2 - d * d, 0.0))
    return (d * dy + sgn * dx * root) / dr2, (-d * dx + sgn * dy * root) / dr2


@kernel
def lookahead_point(path, i0, i1, x, y, c, s, dist):
    """Nav2's ``getLookAheadPoint`` on poses i0..i1-1 in the robot frame: (x_c, y_c) [m]."""
    px, py = 0.0, 0.0
    for i in range(i0, i1):
        bx, by = to_robot(path, i, x, y, c, s)
        if math.hypot(bx, by) >= dist:
            if i == i0:
                return bx, by
            return circle_segment_intersection(px, py, bx, by, dist)
        px, py = bx, by
    return to_robot(path, i1 - 1, x, y, c, s)


@kernel
def pursuit_curvature(xc, yc):
    """kappa = 2 y / (x^2 + y^2) [1/m] of the arc through the carrot (0 when <= 0.001 m^2)."""
    d2 = xc * xc + yc * yc
    return 2.0 * yc / d2 if d2 > 0.001 else 0.0


@kernel
def curvature_constraint(v, kappa, min_radius):
    """Nav2's ``curvatureConstraint``: v (1 - |R - r_min| / r_min) when R = 1/|kappa| < r_min."""
    radius = abs(1.0 / kappa) if kappa != 0.0 else math.inf
    if radius < min_radius:
        return v * (1.0 - abs(radius - min_radius) / min_radius)
    return v


@kernel
def approach_constraint(v, remaining, goal_dist, v_min, scaling_dist):
    """Nav2's ``approachVelocityConstraint``: remaining [m] is the window's path length,
    goal_dist [m] the Euclidean distance to its last pose."""
    scale = goal_dist / scaling_dist if remaining < scaling_dist else 1.0
    return min(v, max(v * scale, v_min))


@kernel
def rotate_to_heading(angle, w_meas, dt, rp):
    """Nav2's ``rotateToHeading``: w [rad/s] toward ``angle`` [rad], accel-limited over dt [s]."""
    sgn = 1.0 if angle > 0.0 else -1.0
    acc = rp[MAX_ANGULAR_ACCEL] * dt
    w = max(w_meas - acc, min(w_meas + acc, sgn * rp[ROTATE_ANGULAR_VEL]))
    w_stop = math.sqrt(2.0 * rp[MAX_ANGULAR_ACCEL] * abs(angle))
    return sgn * w_stop if abs(w) > w_stop else w


@kernel
def rpp_window(x, y, path, rp, st):
    """Nav2's RPP ``transformGlobalPlan``: (i0, i1) of the poses to use; moves ``st[ST_INDEX]``."""
    start = int(st[ST_INDEX])
    upper = first_after_distance(path, start, rp[MAX_SEARCH_DIST])
    i0 = closest_index(path, start, upper, x, y)
    if upper != start and path.shape[0] > 1 and i0 == upper - 1:  # keep two poses
        i0 = max(upper - 2, start)
    st[ST_INDEX] = i0
    return i0, window_end(path, i0, x, y, rp[LOCAL_EXTENT])


@kernel
def rpp_step(x, y, th, v, w, dt, path, rp, st):
    """One RPP command from the pose (x [m], y [m], th [rad]), the measured (v [m/s],
    w [rad/s]) and the control period dt [s]: (v_c [m/s], w_c [rad/s], status).

    ``path`` (n, 3) float64, ``rp`` from :func:`pack_rpp`, ``st`` from :func:`rpp_state`
    (updated in place).  Equations: the module docstring.
    """
    if path.shape[0] < 1 or path.shape[1] < 3 or st.shape[0] < N_STATE:
        raise ValueError('path must be (n, 3) with n >= 1 and st a state vector of N_STATE')
    status = step_status(x, y, th, v, w, path, rp[XY_GOAL_TOL], rp[YAW_GOAL_TOL], st, ST_GOAL_XY,
                         int(st[ST_INDEX]))
    if status != FOLLOWING:
        return 0.0, 0.0, status
    i0, i1 = rpp_window(x, y, path, rp, st)
    if i1 <= i0:
        return 0.0, 0.0, NO_VALID_CONTROL
    c, s = math.cos(th), math.sin(th)
    la = rp[LOOKAHEAD_DIST]
    if rp[USE_VELOCITY_SCALED_LOOKAHEAD] != 0.0:
        la = min(max(abs(v) * rp[LOOKAHEAD_TIME], rp[MIN_LOOKAHEAD_DIST]), rp[MAX_LOOKAHEAD_DIST])
    xc, yc = lookahead_point(path, i0, i1, x, y, c, s, la)
    kappa = pursuit_curvature(xc, yc)
    xr, yr = xc, yc  # the point rotate-to-path looks at
    if rp[USE_FIXED_CURVATURE_LOOKAHEAD] != 0.0:
        xr, yr = lookahead_point(path, i0, i1, x, y, c, s, rp[CURVATURE_LOOKAHEAD_DIST])
        kappa = pursuit_curvature(xr, yr)
    if rp[USE_ROTATE_TO_HEADING] != 0.0:
        if st[ST_XY_REACHED] == 0.0 and math.hypot(xc, yc) < rp[XY_GOAL_TOL]:
            st[ST_XY_REACHED] = 1.0
        if st[ST_XY_REACHED] != 0.0:
            return 0.0, rotate_to_heading(wrap_angle(path[i1 - 1, 2] - th), w, dt, rp), ROTATING
        a = math.atan2(yr, xr)
        if abs(a) > rp[ROTATE_MIN_ANGLE]:
            return 0.0, rotate_to_heading(a, w, dt, rp), ROTATING
    vd = rp[DESIRED_LINEAR_VEL]
    vc = curvature_constraint(vd, kappa, rp[MIN_RADIUS]) if rp[USE_REGULATED_SCALING] != 0.0 else vd
    vc = max(min(vd, vc), rp[MIN_SPEED])
    gx, gy = to_robot(path, i1 - 1, x, y, c, s)
    vc = approach_constraint(vc, path_length(path, i0, i1), math.hypot(gx, gy),
                             rp[MIN_APPROACH_VEL], rp[APPROACH_DIST])
    vc = min(max(abs(vc), 0.0), vd)
    return vc, vc * kappa, FOLLOWING

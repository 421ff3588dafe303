"""Reference trajectories: pose, twist and twist derivative of the reference robot at t.

All trajectories share one interface, :func:`reference_state`, on a packed vector ``tp``
(see :func:`pack_trajectory`) so that the batch simulator, the reference node and the error
transform (``strategy.prediction: trajectory``) evaluate the same function.  A path
(:mod:`.path`) is one more kind: its packed samples follow the header of ``tp``.  Every kind
may be anchored: a rigid motion (rotation by ANCHOR_THETA, then translation by (ANCHOR_X,
ANCHOR_Y)) applied to the pose, the twist unchanged (``scenario.anchor: robot``, see
:func:`anchor_motion`).

Reference: eq. (29) of the paper; DESIGN.md section 3 ("Reference robot"), section 4.
"""
import math

import numpy as np

from diffbot_interception.core._jit import kernel
from diffbot_interception.core.angles import wrap_angle
from diffbot_interception.core.paths.timed import pack_path, path_end_time, path_state_at
from diffbot_interception.core.spec import TRAJECTORIES

CIRCLE, LINE, FIGURE_EIGHT, PATH = range(4)
#: layout of the packed trajectory vector tp; a PATH's pack_path vector starts at PATH_START
(KIND, X0, Y0, THETA0, V_D, W_D, SIZE, ANCHORED, ANCHOR_X, ANCHOR_Y, ANCHOR_THETA,
 PATH_START) = range(12)
assert TRAJECTORIES.index('path') == PATH


def pack_trajectory(scenario, timed=None, anchor=None) -> np.ndarray:
    """``tp[KIND, X0 [m], Y0 [m], THETA0 [rad], V_D [m/s], W_D [rad/s], SIZE [m], ANCHORED,
    ANCHOR_X [m], ANCHOR_Y [m], ANCHOR_THETA [rad]]``, then for a path its packed samples.

    Parameters
    ----------
    scenario : ``cfg.scenario``
    timed : :class:`.path.TimedPath`, required when ``scenario.trajectory`` is ``path``
    anchor : (x [m], y [m], theta [rad]) rigid motion of :func:`anchor_motion`, or None
    """
    kind = TRAJECTORIES.index(scenario.trajectory)
    tp = np.zeros(PATH_START)
    tp[KIND] = kind
    tp[X0], tp[Y0], tp[THETA0] = scenario.ref_x0, scenario.ref_y0, scenario.ref_theta0
    tp[V_D], tp[W_D], tp[SIZE] = scenario.v_d, scenario.w_d, scenario.eight_size
    if anchor is not None:
        tp[ANCHORED] = 1.0
        tp[ANCHOR_X], tp[ANCHOR_Y], tp[ANCHOR_THETA] = (float(a) for a in anchor)
    if kind != PATH:
        return tp
    if timed is None:
        raise ValueError("scenario.trajectory 'path' needs its timed path to be packed")
    return np.concatenate((tp, pack_path(timed)))


def anchor_motion(start, pose) -> tuple:
    """The rigid motion (x [m], y [m], theta [rad]) that takes pose ``start`` to ``pose``.

    Both are (x, y, theta); the motion rotates by theta = theta_pose - theta_start about the
    origin, then translates, so that ``start`` lands on ``pose`` with its heading.
    """
    th = float(pose[2]) - float(start[2])
    c, s = math.cos(th), math.sin(th)
    return (float(pose[0]) - (c * start[0] - s * start[1]),
            float(pose[1]) - (s * start[0] + c * start[1]), th)


@kernel
def unicycle_arc(x0, y0, th0, v, w, t):
    """Pose after driving constant (v [m/s], w [rad/s]) for t [s] from (x0, y0, th0).

    Exact integral of the kinematic model (1) for constant inputs: the paper's circle
    (29) is this arc from (4, 0, pi/2) with (v_d, w_d) = (4, 1).
    """
    th = th0 + w * t
    if abs(w) < 1e-12:
        return x0 + v * t * math.cos(th0), y0 + v * t * math.sin(th0), th
    r = v / w
    return x0 + r * (math.sin(th) - math.sin(th0)), y0 - r * (math.cos(th) - math.cos(th0)), th


@kernel
def _figure_eight(tp, t):
    a, om = tp[SIZE], tp[W_D]
    s1, c1 = math.sin(om * t), math.cos(om * t)
    s2, c2 = math.sin(2 * om * t), math.cos(2 * om * t)
    xd, yd = a * om * c1, a * om * c2
    xdd, ydd = -a * om * om * s1, -2 * a * om * om * s2
    xddd, yddd = -a * om ** 3 * c1, -4 * a * om ** 3 * c2
    v2 = xd * xd + yd * yd
    v = math.sqrt(v2)
    cross = xd * ydd - yd * xdd
    dot = xd * xdd + yd * ydd
    w = cross / v2
    dw = ((xd * yddd - yd * xddd) * v2 - 2 * cross * dot) / (v2 * v2)
    return tp[X0] + a * s1, tp[Y0] + 0.5 * a * s2, math.atan2(yd, xd), v, w, dot / v, dw


@kernel
def _unanchored(tp, t):
    kind = int(tp[KIND])
    if kind == PATH:
        return path_state_at(tp, PATH_START, t)
    if kind == FIGURE_EIGHT:
        return _figure_eight(tp, t)
    w = tp[W_D] if kind == CIRCLE else 0.0
    x, y, th = unicycle_arc(tp[X0], tp[Y0], tp[THETA0], tp[V_D], w, t)
    return x, y, th, tp[V_D], w, 0.0, 0.0


@kernel
def reference_state(tp, t):
    """Reference (x_r [m], y_r [m], theta_r [rad], v_r [m/s], w_r [rad/s], dv_r, dw_r) at t [s].

    - circle: a unicycle driving (v_d, w_d) from (ref_x0, ref_y0, ref_theta0), eq. (29);
    - line: the same with w = 0;
    - figure_eight: x = x0 + A sin(w_d t), y = y0 + A/2 sin(2 w_d t), heading the tangent;
    - path: :func:`.path.path_state_at` of the samples behind the header (held at its end).

    Anchored (tp[ANCHORED] = 1): the pose moved rigidly by (ANCHOR_X, ANCHOR_Y, ANCHOR_THETA),
    theta wrapped; the twist and its derivative are frame-free and unchanged.
    """
    x, y, th, v, w, dv, dw = _unanchored(tp, t)
    if tp[ANCHORED] == 0.0:
        return x, y, th, v, w, dv, dw
    x, y = rigid_motion(tp[ANCHOR_X], tp[ANCHOR_Y], tp[ANCHOR_THETA], x, y)
    return x, y, wrap_angle(th + tp[ANCHOR_THETA]), v, w, dv, dw


@kernel
def rigid_motion(ax, ay, ath, x, y):
    """Point (x, y) [m] rotated by ath [rad] about the origin, then moved by (ax, ay) [m]."""
    c, s = math.cos(ath), math.sin(ath)
    return ax + c * x - s * y, ay + s * x + c * y


def reference_end(tp):
    """(t_end [s], x [m], y [m]): when a path's reference starts holding, and where; None for
    the built-in curves, which never end."""
    if int(tp[KIND]) != PATH:
        return None
    t_end = path_end_time(tp, PATH_START)
    x, y = reference_state(tp, t_end + 1.0)[:2]
    return t_end, x, y


def goal_reached(end, t, x, y, tolerance) -> bool:
    """True when the reference holds its end (t >= t_end [s]) and the robot at (x, y) [m] is
    within ``tolerance`` [m] of it; ``end`` is :func:`reference_end` (None: never)."""
    if end is None:
        return False
    t_end, gx, gy = end
    return bool(t >= t_end and math.hypot(x - gx, y - gy) <= tolerance)


def goal_step(end, t, xy, tolerance):
    """The first sample k of ``t`` (steps,) [s], ``xy`` (steps, 2) [m] at which
    :func:`goal_reached` holds (where the plant ends a run), or None."""
    if end is None:
        return None
    for k in np.flatnonzero(np.asarray(t) >= end[0]):
        if goal_reached(end, t[k], xy[k, 0], xy[k, 1], tolerance):
            return int(k)
    return None

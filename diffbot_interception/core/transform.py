"""Interception error transform: posture error (4) for three desired orientations.

Only theta_e depends on the strategy; x_e and y_e always use the reference position.
The block is independent of the control law (section 3.1).

Reference: eqs. (3)-(5), (19)-(20); DESIGN.md section 3 ("Desired orientation").
"""
import math

import numpy as np

from diffbot_interception.core._jit import kernel
from diffbot_interception.core.angles import wrap_angle  # noqa: F401  (re-exported: eqs. 19-20 belong to this block)
from diffbot_interception.core.spec import STRATEGIES
from diffbot_interception.core.trajectories import reference_state

REFERENCE, LINE_OF_SIGHT, INTERCEPTION = 0, 1, 2
TANGENT, TRAJECTORY = 0, 1
#: layout of the packed strategy vector sp: strategy code, horizon T_h [s], prediction code,
#: aim radius [m]
STRATEGY_CODE, T_H, PREDICTION, AIM_RADIUS = range(4)


def pack_strategy(strategy) -> np.ndarray:
    """``sp[STRATEGY_CODE, T_H, PREDICTION, AIM_RADIUS]``; T_h is ``strategy.horizon``."""
    sp = np.zeros(4)
    sp[STRATEGY_CODE] = STRATEGIES.index(strategy.name)
    sp[T_H] = strategy.horizon
    sp[PREDICTION] = TANGENT if strategy.prediction == 'tangent' else TRAJECTORY
    sp[AIM_RADIUS] = strategy.aim_radius
    return sp


@kernel
def posture_error(x, y, th, x_d, y_d, th_d):
    """Posture error in the robot frame, eq. (4): (x_e [m], y_e [m], theta_e [rad])."""
    c, s = math.cos(th), math.sin(th)
    dx, dy = x_d - x, y_d - y
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(th_d - th)


@kernel
def virtual_reference(sp, tp, t, x_r, y_r, th_r, v_r):
    """Virtual reference (x_vr, y_vr) [m] a horizon T_h ahead of the reference.

    prediction ``tangent``: x_vr = x_r + T_h v_r cos(theta_r), y_vr likewise;
    ``trajectory``: the exact future position p_r(t + T_h) of trajectory ``tp``.
    """
    return virtual_reference_as(sp[PREDICTION], sp, tp, t, x_r, y_r, th_r, v_r)


@kernel
def virtual_reference_as(prediction, sp, tp, t, x_r, y_r, th_r, v_r):
    """:func:`virtual_reference` with the prediction code given: a constant ``prediction``
    compiles only its branch into a caller (the batch simulator's specialised loops)."""
    T_h = sp[T_H]
    if prediction == TRAJECTORY:
        fut = reference_state(tp, t + T_h)
        return fut[0], fut[1]
    return x_r + T_h * v_r * math.cos(th_r), y_r + T_h * v_r * math.sin(th_r)


#: a squared distance this far (relative) beyond aim_radius^2 (not subnormal) is beyond it
#: whatever the round-off of the squares and of hypot
_FAR = 1.0 + 1e-6


@kernel
def desired_orientation(code, x, y, x_r, y_r, th_r, x_vr, y_vr, aim_radius):
    """theta_d [rad]: theta_d1 = theta_r, theta_d2 = theta_TR, theta_d3 = theta_TVR.

    theta_TR and theta_TVR aim from the robot at a point (the reference, the virtual
    reference), undefined where that point reaches the robot: a path's reference at rest
    at its start and its held end.  Closer than ``aim_radius`` [m] (d < aim_radius) the
    aim blends into theta_r: theta_d = theta_r + (d / aim_radius) wrap(theta_aim - theta_r),
    continuous in d; at d >= aim_radius (always, in the paper's scenario) it is the aim.
    """
    if code == REFERENCE:
        return th_r
    px, py = (x_r, y_r) if code == LINE_OF_SIGHT else (x_vr, y_vr)
    aim = math.atan2(py - y, px - x)
    dx, dy = px - x, py - y
    if dx * dx + dy * dy > _FAR * (aim_radius * aim_radius) and (aim_radius > 1e-150 or
                                                                 aim_radius == 0.0):
        return aim  # surely d >= aim_radius: no hypot (issue 25 item 4)
    d = math.hypot(dx, dy)
    if d >= aim_radius:
        return aim
    return th_r + (d / aim_radius) * wrap_angle(aim - th_r)


@kernel
def strategy_aim(sp, tp, t, x, y, x_r, y_r, th_r, v_r):
    """What strategy ``sp`` steers toward: (x_vr [m], y_vr [m], theta_d [rad]).

    (x_vr, y_vr) is the virtual reference of :func:`virtual_reference` for
    ``interception`` and the reference position (x_r, y_r) otherwise; theta_d is the
    desired orientation of :func:`desired_orientation`.  Viewers draw both (/markers).
    """
    return strategy_aim_as(int(sp[STRATEGY_CODE]), sp[PREDICTION], sp, tp, t, x, y, x_r, y_r,
                           th_r, v_r)


@kernel
def strategy_aim_as(code, prediction, sp, tp, t, x, y, x_r, y_r, th_r, v_r):
    """:func:`strategy_aim` with the strategy and prediction codes given (constants in a
    specialised caller compile only their branch)."""
    x_vr, y_vr = x_r, y_r
    if code == INTERCEPTION:
        x_vr, y_vr = virtual_reference_as(prediction, sp, tp, t, x_r, y_r, th_r, v_r)
    return x_vr, y_vr, desired_orientation(code, x, y, x_r, y_r, th_r, x_vr, y_vr, sp[AIM_RADIUS])


@kernel
def tracking_error_aim(sp, tp, t, x, y, th, x_r, y_r, th_r, v_r):
    """:func:`tracking_error` and the strategy's aim (:func:`strategy_aim`) of one sample.

    Returns (x_e [m], y_e [m], theta_e [rad], theta_e_pose [rad], x_vr [m], y_vr [m],
    theta_d [rad]).
    """
    x_vr, y_vr, th_d = strategy_aim(sp, tp, t, x, y, x_r, y_r, th_r, v_r)
    x_e, y_e, th_e = posture_error(x, y, th, x_r, y_r, th_d)
    return x_e, y_e, th_e, wrap_angle(th_r - th), x_vr, y_vr, th_d


@kernel
def tracking_error(sp, tp, t, x, y, th, x_r, y_r, th_r, v_r):
    """Posture error (x_e, y_e, theta_e) of strategy ``sp`` and the pose variant's theta_e.

    Returns (x_e [m], y_e [m], theta_e [rad], theta_e_pose [rad]) where
    theta_e_pose = wrap(theta_r - theta) compares strategies on equal terms.
    """
    return tracking_error_as(int(sp[STRATEGY_CODE]), sp[PREDICTION], sp, tp, t, x, y, th, x_r,
                             y_r, th_r, v_r)


@kernel
def tracking_error_as(code, prediction, sp, tp, t, x, y, th, x_r, y_r, th_r, v_r):
    """:func:`tracking_error` with the strategy and prediction codes given (constants in a
    specialised caller compile only their branch)."""
    x_vr, y_vr, th_d = strategy_aim_as(code, prediction, sp, tp, t, x, y, x_r, y_r, th_r, v_r)
    x_e, y_e, th_e = posture_error(x, y, th, x_r, y_r, th_d)
    return x_e, y_e, th_e, wrap_angle(th_r - th)

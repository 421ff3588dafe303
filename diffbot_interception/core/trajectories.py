"""Reference trajectories: pose, twist and twist derivative of the reference robot at t.

All trajectories share one interface, :func:`reference_state`, on a packed parameter
vector ``tp`` (see :func:`pack_trajectory`) so that the batch simulator and the
reference node evaluate the same function.

Reference: eq. (29) of the paper; DESIGN.md section 3 ("Reference robot").
"""
import math

import numpy as np

from ._jit import kernel
from .spec import TRAJECTORIES

CIRCLE, LINE, FIGURE_EIGHT = 0, 1, 2
#: layout of the packed trajectory vector tp
KIND, X0, Y0, THETA0, V_D, W_D, SIZE = range(7)


def pack_trajectory(scenario) -> np.ndarray:
    """``tp[KIND, X0 [m], Y0 [m], THETA0 [rad], V_D [m/s], W_D [rad/s], SIZE [m]]``."""
    tp = np.zeros(7)
    tp[KIND] = TRAJECTORIES.index(scenario.trajectory)
    tp[X0], tp[Y0], tp[THETA0] = scenario.ref_x0, scenario.ref_y0, scenario.ref_theta0
    tp[V_D], tp[W_D], tp[SIZE] = scenario.v_d, scenario.w_d, scenario.eight_size
    return tp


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
def reference_state(tp, t):
    """Reference (x_r [m], y_r [m], theta_r [rad], v_r [m/s], w_r [rad/s], dv_r, dw_r) at t [s].

    - circle: a unicycle driving (v_d, w_d) from (ref_x0, ref_y0, ref_theta0), eq. (29);
    - line: the same with w = 0;
    - figure_eight: x = x0 + A sin(w_d t), y = y0 + A/2 sin(2 w_d t), heading the tangent.
    """
    kind = int(tp[KIND])
    if kind == FIGURE_EIGHT:
        return _figure_eight(tp, t)
    w = tp[W_D] if kind == CIRCLE else 0.0
    x, y, th = unicycle_arc(tp[X0], tp[Y0], tp[THETA0], tp[V_D], w, t)
    return x, y, th, tp[V_D], w, 0.0, 0.0

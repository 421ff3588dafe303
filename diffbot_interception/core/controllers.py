"""Kinematic control laws: FOSMC (21)-(24), hybrid prescribed-time (25)-(26), Kanayama.

Every law maps the posture error and the reference feed-forward (v_r, w_r) to a
velocity command (v_c [m/s], w_c [rad/s]) and a guard flag (1 when a singularity
floor acted).  Parameters are packed once by :func:`pack_controller`.

References: Martins & Bertol (2022) as eqs. (21)-(24); Nasab, Badiei & Asemani (2025)
as eqs. (25)-(26); Kanayama et al., "A stable tracking control method for an
autonomous mobile robot", ICRA 1990.  DESIGN.md section 3 (FOSMC, HPTC).
"""
import math

import numpy as np

from diffbot_interception.core._jit import kernel
from diffbot_interception.core.spec import CONTROLLERS, FOLLOWERS, STRATEGIES
from diffbot_interception.core.steady_error import KI_V, mark_limited, pack_steady_error, steady_error, steady_error_on

FOSMC, HPTC, KANAYAMA = 0, 1, 2
# layout of the packed controller vector cp
(PHI, L1, L2, L3, G1, G2, FLOOR, SCHED, GAMMA1, GAMMA2, T_P, EPS_X, EPS_T,
 K_X, K_Y, K_TH, CODE) = range(17)
#: layout of the packed limits vector lp (NaN = no limit): the ``limits.*`` keys, then the
#: speed limit of the ``speed_limit`` input (V_CAP, W_CAP; NaN until one comes, set by the node),
#: then GAIN_V, GAIN_W: the driver's static gains the commands are divided by before the
#: limits (1: no compensation)
(V_MAX, W_MAX, A_MAX, ALPHA_MAX, V_REVERSE, DECEL, ALPHA_DECEL, KEEP_CURVATURE, V_CAP,
 W_CAP, GAIN_V, GAIN_W) = range(12)
N_LIMITS = 12


def pack_controller(cfg) -> np.ndarray:
    """The controller vector ``cp`` of ``cfg.controller.name`` and ``cfg.strategy.name``.

    FOSMC takes ``fosmc.gains.<strategy>`` and ``fosmc.phi``; HPTC's FOSMC phase takes
    ``hptc.gains`` and ``hptc.phi`` (Table 2's phi_e, DESIGN.md section 3).
    """
    f, h, k = cfg.fosmc, cfg.hptc, cfg.kanayama
    name = cfg.controller.name
    if name in FOLLOWERS:
        raise ValueError(f'controller.name={name!r} is a path follower (it follows the pose and '
                         f'the path, not the tracking error): pack it with '
                         f'core.followers.from_config.follower_params')
    if name == 'hptc':
        phi, gains = h.phi, h.gains
    else:
        phi, gains = f.phi, f.gains_for(cfg.strategy.name)
    assert cfg.strategy.name in STRATEGIES
    cp = np.array([phi, f.lambda1, f.lambda2, f.lambda3, gains[0], gains[1],
                   f.singularity_floor, 1.0 if f.lambda2_schedule == 'bounded' else 0.0,
                   h.gamma1, h.gamma2, h.t_p, h.eps_x, h.eps_t,
                   k.k_x, k.k_y, k.k_theta, CONTROLLERS.index(name)], dtype=np.float64)
    assert cp.shape[0] == KI_V  # the steady-error term's slots follow (core.steady_error)
    return np.concatenate((cp, pack_steady_error(cfg.controller)))


@kernel
def sat(s, phi):
    """Boundary-layer saturation: s/phi clipped to [-1, 1] (section 3.3)."""
    r = s / phi
    return 1.0 if r > 1.0 else (-1.0 if r < -1.0 else r)


@kernel
def sliding_surface(x_e, y_e, th_e, l1, l2, l3):
    """sigma = [lambda1 x_e, lambda2 y_e + lambda3 theta_e], whose Jacobian gives (22)."""
    return l1 * x_e, l2 * y_e + l3 * th_e


@kernel
def fosmc(x_e, y_e, th_e, v_r, w_r, cp):
    """First-order sliding mode control, eqs. (21)-(24).

    .. math:: V_c = -B_{0\\sigma}^{-1} A_{0\\sigma} - G\\,\\mathrm{sat}(\\sigma^*/\\phi),
              \\quad \\sigma^* = B_{0\\sigma}^T \\sigma

    with B_0sigma = [[-l1, l1 y_e], [0, -(l2 x_e + l3)]].  |l2 x_e + l3| is floored at
    ``cp[FLOOR] * lambda3`` (sign kept) so B_0sigma stays invertible; the flag reports it.
    """
    l1, l2, l3 = cp[L1], cp[L2], cp[L3]
    if cp[SCHED] > 0.5:  # condition (24) applied literally
        l2 = l3 * min(l2 / l3, 1.0 / (abs(x_e) + 1.0))
    c = l2 * x_e + l3
    floor = cp[FLOOR] * l3
    guarded = 0
    if abs(c) < floor:
        c = floor if c >= 0.0 else -floor
        guarded = 1
    s1, s2 = sliding_surface(x_e, y_e, th_e, l1, l2, l3)
    a1 = l1 * v_r * math.cos(th_e)
    a2 = l2 * v_r * math.sin(th_e) + l3 * w_r
    # sigma* = B^T sigma (22), then B^-1 with B = [[-l1, l1 y_e], [0, -c]]
    ss1 = -l1 * s1
    ss2 = l1 * y_e * s1 - c * s2
    w_ff = a2 / c
    v_ff = (a1 + l1 * y_e * w_ff) / l1
    v = v_ff - cp[G1] * sat(ss1, cp[PHI])
    w = w_ff - cp[G2] * sat(ss2, cp[PHI])
    return v, w, guarded


@kernel
def hptc(t, x_e, y_e, th_e, v_r, w_r, cp):
    """Hybrid prescribed-time control: eqs. (25)-(26) for t < t_p, then :func:`fosmc`.

    Guards: |x_e| floored at eps_x (sign kept), t_p - t floored at eps_t.
    """
    if t >= cp[T_P]:
        return fosmc(x_e, y_e, th_e, v_r, w_r, cp)
    guarded = 0
    xs = x_e
    if abs(xs) < cp[EPS_X]:
        xs = cp[EPS_X] if x_e >= 0.0 else -cp[EPS_X]
        guarded = 1
    tau = cp[T_P] - t
    if tau < cp[EPS_T]:
        tau = cp[EPS_T]
        guarded = 1
    # (t - t_p) = -tau in (25)-(26)
    w = (v_r * math.sin(th_e) + cp[GAMMA1] * y_e / tau) / xs
    v = v_r * math.cos(th_e) + y_e * w + cp[GAMMA2] * x_e / tau
    return v, w, guarded


@kernel
def kanayama(x_e, y_e, th_e, v_r, w_r, cp):
    """Kanayama (1990): v = v_r cos(theta_e) + K_x x_e, w = w_r + v_r (K_y y_e + K_th sin theta_e)."""
    v = v_r * math.cos(th_e) + cp[K_X] * x_e
    w = w_r + v_r * (cp[K_Y] * y_e + cp[K_TH] * math.sin(th_e))
    return v, w, 0


@kernel
def control(t, x_e, y_e, th_e, v_r, w_r, cp):
    """Dispatch to the law coded in ``cp[CODE]``: (v_c [m/s], w_c [rad/s], guard flag)."""
    code = int(cp[CODE])
    if code == HPTC:
        return hptc(t, x_e, y_e, th_e, v_r, w_r, cp)
    if code == KANAYAMA:
        return kanayama(x_e, y_e, th_e, v_r, w_r, cp)
    return fosmc(x_e, y_e, th_e, v_r, w_r, cp)


def pack_limits(limits) -> np.ndarray:
    """``lp`` (layout above) of ``limits.*``; the speed-limit slots V_CAP, W_CAP are NaN."""
    lp = np.full(N_LIMITS, np.nan)
    lp[V_MAX], lp[W_MAX], lp[A_MAX], lp[ALPHA_MAX] = (limits.v_max, limits.w_max, limits.a_max,
                                                      limits.alpha_max)
    lp[V_REVERSE], lp[DECEL], lp[ALPHA_DECEL] = (limits.v_reverse_max, limits.decel_max,
                                                 limits.alpha_decel_max)
    lp[KEEP_CURVATURE] = 1.0 if limits.saturation == 'curvature' else 0.0
    lp[GAIN_V], lp[GAIN_W] = limits.gain_v, limits.gain_w
    return lp


def speed_caps(limit: float, percentage: bool, v_max: float, w_max: float) -> tuple:
    """(V_CAP [m/s], W_CAP [rad/s]) of a Nav2 SpeedLimit (nav2_msgs/msg/SpeedLimit).

    Nav2's meaning: 0 (and 100 %) is no limit; ``percentage``: ``limit`` is 0-100 % of the
    maximum speed, applied to v_max and w_max alike (as Nav2's DWB KinematicsHandler);
    else ``limit`` [m/s] caps |v| (with curvature kept, w follows).  An axis without a
    maximum (NaN) is not capped by a percentage.  Raises ValueError for a negative or
    non-finite limit or a percentage above 100.
    """
    if not math.isfinite(limit) or limit < 0.0 or (percentage and limit > 100.0):
        top = '100 %' if percentage else 'inf m/s'
        raise ValueError(f'speed_limit {limit!r} outside [0, {top}] (0: no limit)')
    if limit == 0.0 or (percentage and limit == 100.0):
        return math.nan, math.nan
    if percentage:
        return v_max * limit / 100.0, w_max * limit / 100.0
    return limit, math.nan


@kernel
def _clip(value, bound):
    if bound != bound:  # NaN: no limit
        return value
    return max(-bound, min(bound, value))


@kernel
def _least(a, b):
    """The smaller of two bounds, NaN meaning none."""
    if a != a:
        return b
    if b != b:
        return a
    return min(a, b)


@kernel
def _saturate(v, w, lp):
    """The velocity bounds on (v, w): per axis, or (lp[KEEP_CURVATURE]) both scaled by one
    factor so that w / v is kept.  A reverse limit of 0 forbids reversing: v clamped to
    0, w kept (a turn in place: no curvature to keep)."""
    v_hi = _least(lp[V_MAX], lp[V_CAP])
    v_lo = _least(v_hi, lp[V_REVERSE])
    w_hi = _least(lp[W_MAX], lp[W_CAP])
    if lp[KEEP_CURVATURE] < 0.5:
        if v_lo == v_hi or v_lo != v_lo:
            return _clip(v, v_hi), _clip(w, w_hi)
        return max(-v_lo, min(v_hi if v_hi == v_hi else v, v)), _clip(w, w_hi)
    if v < 0.0 and v_lo == 0.0:
        return 0.0, _clip(w, w_hi)
    scale = 1.0
    if v > 0.0 and v > v_hi:
        scale = v_hi / v
    elif v < 0.0 and -v > v_lo:
        scale = v_lo / -v
    if abs(w) > w_hi:
        scale = min(scale, w_hi / abs(w))
    if scale == 1.0:
        return v, w
    v, w = v * scale, w * scale  # on the bound up to round-off: clamped to it exactly
    if v > v_hi:
        v = v_hi
    elif v < -v_lo:
        v = -v_lo
    return v, _clip(w, w_hi)


@kernel
def _rate(value, prev, up, down, dt):
    """``value`` with its change from ``prev`` limited to ``up * dt`` while |value| grows
    (same sign) and to ``down * dt`` (NaN: ``up``) while it shrinks or changes sign."""
    growing = abs(value) > abs(prev) and value * prev >= 0.0
    bound = up if (growing or down != down) else down
    return prev + _clip(value - prev, bound * dt)


@kernel
def limit_command(v, w, v_prev, w_prev, dt, lp):
    """The command pipeline's last two stages: gain compensation, then the safety envelope
    (the velocity bounds of :func:`_saturate`, the acceleration / deceleration limits).

    The control law's (v, w) (plus any steady-error term) is divided by the driver's static
    gains ``lp[GAIN_V]``, ``lp[GAIN_W]`` (a driver achieving k u of a command u gets u / k,
    so it achieves u; 1: unchanged); then a non-finite command gives (0, 0); then the
    velocity and rate limits of ``lp``, in command space (what the driver receives).
    Returns (v [m/s], w [rad/s], 1 if the command was not finite else 0).
    """
    v, w = v / lp[GAIN_V], w / lp[GAIN_W]
    if not (math.isfinite(v) and math.isfinite(w)):
        return 0.0, 0.0, 1
    v, w = _saturate(v, w, lp)
    if dt > 0.0:
        v = _rate(v, v_prev, lp[A_MAX], lp[DECEL], dt)
        w = _rate(w, w_prev, lp[ALPHA_MAX], lp[ALPHA_DECEL], dt)
    return v, w, 0


#: relative change of the command that counts as a limit acting (below: the rate limit's round-off)
SATURATION_TOL = 1e-9


@kernel
def saturated(v0, w0, v, w, lp):
    """True if a limit of ``lp`` acted on the control law's (v0, w0) [m/s, rad/s] to give the
    command (v, w) of :func:`limit_command`: the gain compensation (``lp[GAIN_V]``,
    ``lp[GAIN_W]``) is no limit, and a change below SATURATION_TOL of (1 + |v0| + |w0|) is
    the rate limit's round-off."""
    return abs(v - v0 / lp[GAIN_V]) + abs(w - w0 / lp[GAIN_W]) > \
        SATURATION_TOL * (1.0 + abs(v0) + abs(w0))


def safe_command(t, err, ref, prev, dt, cp, lp, integ=None) -> tuple:
    """The command of the control law ``cp``, its steady-error term (``integ``: its state,
    :mod:`.steady_error`; None or gains zero: none), through the limits ``lp``
    (:func:`limit_command`).

    ``t`` [s] scenario time, ``err`` the posture error (x_e [m], y_e [m], th_e [rad]), ``ref``
    the feed-forward (v_r [m/s], w_r [rad/s]), ``prev`` the previous command (v, w), ``dt`` [s]
    since it.  Returns (v [m/s], w [rad/s], guarded, nonfinite, saturated): a singularity
    floor acted, the law's command was not finite (zero given), a limit acted (:func:`saturated`).
    """
    v0, w0, guarded = control(t, err[0], err[1], err[2], ref[0], ref[1], cp)
    term = integ is not None and steady_error_on(cp)
    if term:
        dv, dw = steady_error(err[0], err[1], err[2], dt, cp, integ, 0)
        v0, w0 = v0 + dv, w0 + dw
    v, w, nonfinite = limit_command(v0, w0, prev[0], prev[1], dt, lp)
    limited = not nonfinite and saturated(v0, w0, v, w, lp)
    if term:
        mark_limited(integ, 0, limited or nonfinite)
    return v, w, guarded, nonfinite, limited

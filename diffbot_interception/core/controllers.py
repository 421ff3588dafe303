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

from ._jit import kernel
from .spec import CONTROLLERS, STRATEGIES

FOSMC, HPTC, KANAYAMA = 0, 1, 2
# layout of the packed controller vector cp
(PHI, L1, L2, L3, G1, G2, FLOOR, SCHED, GAMMA1, GAMMA2, T_P, EPS_X, EPS_T,
 K_X, K_Y, K_TH, CODE) = range(17)
#: layout of the packed limits vector lp (NaN = no limit); GAIN_V, GAIN_W: the driver's
#: static gains the commands are divided by before the limits (1: no compensation)
V_MAX, W_MAX, A_MAX, ALPHA_MAX, GAIN_V, GAIN_W = range(6)


def pack_controller(cfg) -> np.ndarray:
    """The controller vector ``cp`` of ``cfg.controller.name`` and ``cfg.strategy.name``.

    FOSMC takes ``fosmc.gains.<strategy>`` and ``fosmc.phi``; HPTC's FOSMC phase takes
    ``hptc.gains`` and ``hptc.phi`` (Table 2's phi_e, DESIGN.md section 3).
    """
    f, h, k = cfg.fosmc, cfg.hptc, cfg.kanayama
    name = cfg.controller.name
    if name == 'hptc':
        phi, gains = h.phi, h.gains
    else:
        phi, gains = f.phi, getattr(f, 'gains_' + cfg.strategy.name)
    assert cfg.strategy.name in STRATEGIES
    return np.array([phi, f.lambda1, f.lambda2, f.lambda3, gains[0], gains[1],
                     f.singularity_floor, 1.0 if f.lambda2_schedule == 'bounded' else 0.0,
                     h.gamma1, h.gamma2, h.t_p, h.eps_x, h.eps_t,
                     k.k_x, k.k_y, k.k_theta, CONTROLLERS.index(name)], dtype=np.float64)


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
    """``lp[V_MAX [m/s], W_MAX [rad/s], A_MAX [m/s^2], ALPHA_MAX [rad/s^2]]`` (NaN = none)
    and ``lp[GAIN_V, GAIN_W]`` [-] (``limits.gain_v``/``gain_w``)."""
    lp = np.zeros(6)
    lp[V_MAX], lp[W_MAX], lp[A_MAX], lp[ALPHA_MAX] = (limits.v_max, limits.w_max, limits.a_max,
                                                      limits.alpha_max)
    lp[GAIN_V], lp[GAIN_W] = limits.gain_v, limits.gain_w
    return lp


@kernel
def _clip(value, bound):
    if bound != bound:  # NaN: no limit
        return value
    return max(-bound, min(bound, value))


@kernel
def limit_command(v, w, v_prev, w_prev, dt, lp):
    """The command pipeline's last two stages: gain compensation, then the safety envelope.

    The control law's (v, w) (plus any steady-error term) is divided by the driver's static
    gains ``lp[GAIN_V]``, ``lp[GAIN_W]`` (a driver achieving k u of a command u gets u / k,
    so it achieves u; 1: unchanged); then a non-finite command gives (0, 0); then the
    velocity and rate limits of ``lp``, in command space (what the driver receives).
    Returns (v [m/s], w [rad/s], 1 if the command was not finite else 0).
    """
    v, w = v / lp[GAIN_V], w / lp[GAIN_W]
    if not (math.isfinite(v) and math.isfinite(w)):
        return 0.0, 0.0, 1
    v, w = _clip(v, lp[V_MAX]), _clip(w, lp[W_MAX])
    if dt > 0.0:
        v = v_prev + _clip(v - v_prev, lp[A_MAX] * dt)
        w = w_prev + _clip(w - w_prev, lp[ALPHA_MAX] * dt)
    return v, w, 0

"""The command pipeline's steady-error term: integral action with anti-windup (issue 22 item 3).

The pipeline, one for every tracking law, in this order: control law -> steady-error term ->
gain compensation -> safety envelope (the last two: :func:`.controllers.limit_command`).

A driver whose static gain the model does not know (it achieves K u of a command u), or a
constant disturbance, leaves a steady tracking error that the proportional laws (FOSMC in
its boundary layer, Kanayama) do not remove.  The term adds the error's integral, the I of
a PI controller, per step of dt [s]:

    i_x <- i_x + x_e dt,    i_t <- i_t + (theta_e + c_y y_e) dt
    (only while the last command was not limited: conditional integration)
    i_x, i_t clamped so that |k_v i_x| <= v_cap, |k_w i_t| <= w_cap
    v = v_law + k_v i_x,    w = w_law + k_w i_t

with k_v = ``controller.ki_v`` [1/s^2], k_w = ``controller.ki_w`` [1/s^2], c_y =
``controller.ki_y`` [rad/m] (the lateral error's weight in what omega integrates: omega
steers both, as Kanayama's K_y and K_theta weigh them), v_cap = ``controller.i_max_v``
[m/s], w_cap = ``controller.i_max_w`` [rad/s].  The integrals are reset (zero) at the start
and at every new plan.  k_v = k_w = 0 (the default) turns the term off; the simulator then
compiles it out.

Reference: K. J. Astrom and T. Hagglund, Advanced PID Control, ISA 2006, section 3.5
(integrator windup: conditional integration and clamping of the integral).
"""
from __future__ import annotations

import numpy as np

from diffbot_interception.core._jit import kernel

#: slots of the term's parameters in the controller vector cp, after core.controllers' 17
KI_V, KI_W, KI_Y, I_MAX_V, I_MAX_W = 17, 18, 19, 20, 21
#: the term's state: the two integrals and whether the last command was limited (0/1)
I_X, I_T, I_LIMITED, N_STATE = 0, 1, 2, 3


def pack_steady_error(controller) -> np.ndarray:
    """[ki_v, ki_w, ki_y, i_max_v, i_max_w] of ``cfg.controller`` (the cp slots above)."""
    c = controller
    return np.array([c.ki_v, c.ki_w, c.ki_y, c.i_max_v, c.i_max_w], dtype=np.float64)


def steady_error_state() -> np.ndarray:
    """A fresh state (the start, a new plan)."""
    return np.zeros(N_STATE)


@kernel
def steady_error_on(cp) -> bool:
    """Whether the term acts (k_v or k_w not zero)."""
    return cp[KI_V] != 0.0 or cp[KI_W] != 0.0


@kernel
def _clamp(i, k, cap):
    if k == 0.0 or not cap == cap:  # no gain, or no cap (NaN)
        return i
    lim = cap / abs(k)
    return lim if i > lim else (-lim if i < -lim else i)


@kernel
def steady_error(x_e, y_e, th_e, dt, cp, st, o):
    """The term (dv [m/s], dw [rad/s]) for the error (x_e [m], y_e [m], theta_e [rad]) of a
    step of ``dt`` [s]; integrates ``st[o + I_X]``, ``st[o + I_T]`` (module docstring) unless
    ``st[o + I_LIMITED]``, set by :func:`mark_limited` after the limits."""
    if st[o + I_LIMITED] == 0.0:
        st[o + I_X] += x_e * dt
        st[o + I_T] += (th_e + cp[KI_Y] * y_e) * dt
    st[o + I_X] = _clamp(st[o + I_X], cp[KI_V], cp[I_MAX_V])
    st[o + I_T] = _clamp(st[o + I_T], cp[KI_W], cp[I_MAX_W])
    return cp[KI_V] * st[o + I_X], cp[KI_W] * st[o + I_T]


@kernel
def mark_limited(st, o, limited) -> None:
    """Record whether the limits changed this step's command (the next step's integration)."""
    st[o + I_LIMITED] = 1.0 if limited else 0.0

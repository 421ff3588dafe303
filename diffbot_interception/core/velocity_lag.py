"""A driver's velocity loop: pure delay, velocity saturation, rate-limited first-order lag.

Per channel c in (v [m/s], omega [rad/s]) the measured velocity y answers the command u as

.. math::

    r(t) = \\mathrm{sat}_{u_{max}}\\big(k\\, u(t - d)\\big), \\qquad
    \\dot y = \\mathrm{clip}\\Big(\\frac{r - y}{\\tau}, -a_{max}, a_{max}\\Big)

with static gain k (achieved per commanded; the plant's ``plant.k_v``/``k_w``, 1 by
default, applied by the caller to u), delay d [s], velocity saturation u_max (achieved), time constant tau
[s] and rate (acceleration)
saturation a_max [unit/s].  NaN for u_max or a_max means no limit.  Commands are held
between their samples (zero-order hold), so between two breakpoints r is constant and
:func:`lag_segment` gives the exact solution: a ramp at a_max while |r - y| > tau a_max,
then the exponential approach.  This module is the one implementation of the model:
:func:`saturate` and :func:`lag_segment` are scalar kernels (numba-compiled, see
:mod:`._jit`) meant to be called by any plant that steps the model (a batch simulator
calls ``lag_segment(y, saturate(u_delayed, u_max), tau, a_max, dt_plant)`` once per step
with its own delay line); :func:`simulate_lag` runs it over a recorded command sequence.

Reference: issue 13 (identify the driver's velocity loop); the ``velocity_lag`` plant.
"""
import math

import numpy as np

from diffbot_interception.core._jit import JIT_OPTIONS, kernel, numba

#: remainders |r - y| below this [unit] are zero: a long constant command would otherwise
#: decay into subnormal floats, each step of which costs ~10x a normal one
NEGLIGIBLE = 1e-200


@kernel
def saturate(u, u_max):
    """u clipped to [-u_max, u_max] [unit of u]; u_max NaN (or inf) means no limit."""
    if u_max != u_max:
        return u
    return u_max if u > u_max else (-u_max if u < -u_max else u)


@kernel
def lag_segment(y, r, tau, a_max, h):
    """Output [unit] after h [s] of constant target r: tau dy/dt = r - y, |dy/dt| <= a_max.

    Exact for constant r: while |r - y| > tau a_max the output ramps toward r at a_max
    [unit/s]; from there on (or from the start if a_max is NaN) it approaches r as
    r - (r - y) exp(-h/tau), reaching r once the remainder is below NEGLIGIBLE.
    tau <= 0 [s] is a pure rate limiter (y jumps to r if a_max is NaN).  h >= 0.
    """
    e = r - y
    if a_max == a_max and abs(e) > tau * a_max:
        s = 1.0 if e > 0.0 else -1.0
        t_ramp = (abs(e) - tau * a_max) / a_max
        if h <= t_ramp:
            return y + s * a_max * h
        h -= t_ramp
        e = s * tau * a_max
    if tau <= 0.0:
        return r
    rest = e * math.exp(-h / tau)
    return r if abs(rest) < NEGLIGIBLE else r - rest


def _lag_loop(t, u, tau, delay, u_max, a_max, y0, out):
    """out[k] = y(t[k]); between breakpoints t[k] and t[j] + delay the target is constant."""
    n = t.shape[0]
    y = y0
    out[0] = y
    j = 0  # u[j] is the command in force at time s - delay (u[0] before t[0])
    for k in range(n - 1):
        s = t[k]
        s_end = t[k + 1]
        while s < s_end:
            while j + 1 < n and t[j + 1] + delay <= s:
                j += 1
            nxt = t[j + 1] + delay if j + 1 < n else math.inf
            h_end = s_end if s_end < nxt else nxt
            y = lag_segment(y, saturate(u[j], u_max), tau, a_max, h_end - s)
            s = h_end
        out[k + 1] = y


if numba is not None:
    _lag_loop = numba.njit(**JIT_OPTIONS)(_lag_loop)


def _limit(name: str, value) -> float:
    """A limit as a float: None or NaN mean no limit; else it must be > 0."""
    if value is None:
        return math.nan
    value = float(value)
    if math.isnan(value) or value == math.inf:
        return math.nan
    if not value > 0.0:
        raise ValueError(f'simulate_lag: {name} = {value!r} is out of range; allowed > 0, '
                         'or NaN/None (no limit)')
    return value


def simulate_lag(t, u, tau, delay, u_max=None, a_max=None, y0=0.0) -> np.ndarray:
    """Response of the delayed, saturated, rate-limited first-order lag to commands u.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s], non-decreasing (non-uniform allowed).
    u : array_like, shape (n,)
        Commands [unit], each held from its sample time to the next; the command before
        t[0] is taken as u[0].
    tau : float
        Time constant [s], >= 0.
    delay : float
        Pure delay [s], >= 0: the lag sees u(t - delay).
    u_max : float or None
        Velocity saturation [unit], > 0; None or NaN for none.
    a_max : float or None
        Rate saturation [unit/s], > 0; None or NaN for none.
    y0 : float
        Output at t[0] [unit].

    Returns
    -------
    ndarray, shape (n,)
        The output y at the sample times t [unit].
    """
    t = np.ascontiguousarray(t, dtype=np.float64)
    u = np.ascontiguousarray(u, dtype=np.float64)
    if t.ndim != 1 or u.shape != t.shape or t.size == 0:
        raise ValueError(f'simulate_lag: t and u must have the same shape (n,), n >= 1; '
                         f'got {t.shape} and {u.shape}')
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(u))):
        raise ValueError('simulate_lag: t and u must be finite')
    if np.any(np.diff(t) < 0.0):
        raise ValueError('simulate_lag: t must be non-decreasing')
    for name, value in (('tau', tau), ('delay', delay)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f'simulate_lag: {name} = {value!r} is out of range; allowed >= 0')
    if not math.isfinite(y0):
        raise ValueError(f'simulate_lag: y0 = {y0!r} must be finite')
    out = np.empty_like(t)
    _lag_loop(t, u, float(tau), float(delay), _limit('u_max', u_max), _limit('a_max', a_max),
              float(y0), out)
    return out

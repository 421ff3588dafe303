"""Fit the velocity-loop model of :mod:`.velocity_lag` to one channel's command and response.

The fit minimises the simulation (output) error of :func:`~.velocity_lag.simulate_lag`,
which is unbiased under measurement noise, unlike one-step (equation-error) fits:

1. for each delay on a grid of whole sample periods, the time constant by a golden-section
   search on log tau; the best pair starts
2. a Nelder-Mead refinement of (log tau, delay), the model without limits;
3. the same refinement with a velocity saturation, a rate saturation and both, started at
   the best point of a coarse grid below what the data show (the largest smoothed |y|
   reached, the largest smoothed |dy/dt| seen), each grid point with its own tau;
4. a limit is kept only if it lowers the sum of squared errors by LIMIT_GAIN or more and
   actually limits the model (removing it changes the modelled output by more than
   BIND_FRACTION of the output's peak); otherwise it is reported as NaN: not seen.

Reference: issue 13; L. Ljung, "System Identification", 2nd ed., section 7.3 (output error).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from diffbot_interception.core._jit import JIT_OPTIONS, numba
from diffbot_interception.core.odometry import VEL_DEGREE, VEL_HALF, local_poly, noise_std
from diffbot_interception.core.velocity_lag import _lag_loop

TAU_RANGE = (1e-4, 10.0)  # [s] searched for the time constant
MAX_DELAY = 0.5  # [s] longest delay searched
LIMIT_GAIN = 0.02  # relative SSE reduction a saturation must bring to be kept
BIND_FRACTION = 0.01  # ... and its effect on the output, as a fraction of the peak |y|
MIN_SAMPLES = 20
Y0_SAMPLES = 5  # the initial output is the median of the first few measurements
LOG_LIMIT = 30.0  # |log| of a saturation searched (a limit drifting off stays finite)
U_START = np.array([1.0, 0.9, 0.8, 0.7])  # velocity-saturation starts, times the peak |y|
A_START = 2.0 ** -np.arange(5)  # rate-saturation starts, times the peak |dy/dt| seen
GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class ChannelFit:
    """One channel's fitted velocity loop (units of the channel: m/s or rad/s).

    Attributes
    ----------
    tau : float
        Time constant [s].
    delay : float
        Pure delay [s].
    u_max : float
        Velocity saturation [unit]; NaN if it never limited the response.
    a_max : float
        Rate saturation [unit/s]; NaN if it never limited the response.
    r2 : float
        Coefficient of determination of the simulated against the measured output.
    rms : float
        Residual RMS [unit].
    n : int
        Measured samples used.
    y0 : float
        Initial output of the simulation [unit].
    y_peak : float
        Largest |y| of the fitted model on the record [unit]: the range the data cover
        (noise-free, unlike the largest measured |y|).
    rate_peak : float
        Largest |dy/dt| of the fitted model between measured samples [unit/s].
    noise : float
        White-noise std of the measured output [unit].
    """

    tau: float
    delay: float
    u_max: float
    a_max: float
    r2: float
    rms: float
    n: int
    y0: float
    y_peak: float
    rate_peak: float
    noise: float


def nelder_mead(f, x0, step, max_iter=None, xatol=1e-5, fatol=1e-12):
    """Minimise f over R^d from x0 (standard coefficients 1, 2, 0.5, 0.5).

    ``step`` (d,) sizes the initial simplex.  Stops when the simplex spans less than
    xatol in every coordinate and its values differ by less than fatol (relative).
    Returns (x (d,), f(x)).
    """
    x0 = np.asarray(x0, dtype=np.float64)
    d = x0.size
    simplex = np.vstack([x0, x0 + np.diag(np.asarray(step, dtype=np.float64))])
    values = np.array([f(p) for p in simplex])
    for _ in range(max_iter or 200 * d):
        order = np.argsort(values)
        simplex, values = simplex[order], values[order]
        spread = np.max(np.abs(simplex[1:] - simplex[0]))
        if spread < xatol and values[-1] - values[0] <= fatol * max(abs(values[0]), 1e-300):
            break
        centre = simplex[:-1].mean(axis=0)
        xr = centre + (centre - simplex[-1])
        fr = f(xr)
        if fr < values[0]:
            xe = centre + 2.0 * (centre - simplex[-1])
            fe = f(xe)
            simplex[-1], values[-1] = (xe, fe) if fe < fr else (xr, fr)
        elif fr < values[-2]:
            simplex[-1], values[-1] = xr, fr
        else:
            xc = centre + 0.5 * ((xr if fr < values[-1] else simplex[-1]) - centre)
            fc = f(xc)
            if fc < min(fr, values[-1]):
                simplex[-1], values[-1] = xc, fc
            else:
                simplex[1:] = simplex[0] + 0.5 * (simplex[1:] - simplex[0])
                values[1:] = [f(p) for p in simplex[1:]]
    best = int(np.argmin(values))
    return simplex[best], float(values[best])


def golden_min(f, lo, hi, iters=40):
    """Minimum (x, f(x)) of a unimodal f on [lo, hi] by golden-section search."""
    a, b = lo, hi
    c, d = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iters):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - GOLDEN * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + GOLDEN * (b - a)
            fd = f(d)
    return (c, fc) if fc < fd else (d, fd)


def _squared_error(out, idx, y):
    """sum over i of (out[idx[i]] - y[i])^2, without a temporary (nor BLAS threads)."""
    total = 0.0
    for i in range(idx.shape[0]):
        d = out[idx[i]] - y[i]
        total += d * d
    return total


if numba is not None:
    _squared_error = numba.njit(**JIT_OPTIONS)(_squared_error)


class _Problem:
    """The data of one channel and the model's sum of squared errors on it."""

    def __init__(self, t, u, y, y0):
        self.t, self.u = t, u
        self.idx = np.flatnonzero(np.isfinite(y))
        self.y = np.ascontiguousarray(y[self.idx])
        self.y0 = y0
        self._out = np.empty_like(t)

    def simulate(self, tau, delay, u_max=math.nan, a_max=math.nan):
        _lag_loop(self.t, self.u, tau, delay, u_max, a_max, self.y0, self._out)
        return self._out[self.idx]

    def sse(self, tau, delay, u_max=math.nan, a_max=math.nan):
        _lag_loop(self.t, self.u, tau, delay, u_max, a_max, self.y0, self._out)
        return _squared_error(self._out, self.idx, self.y)


def _params(p, kind, dt, max_delay):
    """(tau, delay, u_max, a_max) from the search vector of model ``kind`` ('', 'u', 'a', 'ua')."""
    tau = min(max(math.exp(min(p[0], 10.0)), TAU_RANGE[0]), TAU_RANGE[1])
    delay = min(max(p[1] * dt, 0.0), max_delay)
    rest = iter(np.clip(p[2:], -LOG_LIMIT, LOG_LIMIT))
    u_max = math.exp(next(rest)) if 'u' in kind else math.nan
    a_max = math.exp(next(rest)) if 'a' in kind else math.nan
    return tau, delay, u_max, a_max


def _start(prob, kind, base, y_peak, rate_peak):
    """Best (tau, delay, u_max, a_max) of a coarse grid of the limits in ``kind``.

    A limit started where it does not bind leaves the error flat in it, and a base fit
    that mimics a rate limit by a longer tau may sit far from the limited optimum: so
    each grid point gets its own tau (golden section, delay of the base fit).
    """
    u_grid = y_peak * U_START if 'u' in kind else [math.nan]
    a_grid = rate_peak * A_START if 'a' in kind else [math.nan]
    lo, hi = math.log(TAU_RANGE[0]), math.log(TAU_RANGE[1])
    best = (math.inf, None)
    for u_max in u_grid:
        for a_max in a_grid:
            log_tau, sse = golden_min(
                lambda x: prob.sse(math.exp(x), base[1], u_max, a_max), lo, hi, iters=25)
            best = min(best, (sse, (math.exp(log_tau), base[1], u_max, a_max)),
                       key=lambda b: b[0])
    return best[1]


def _fit_kind(prob, kind, start, dt, max_delay):
    """Nelder-Mead of model ``kind`` from ``start`` (tau, delay, u_max, a_max)."""
    tau, delay, u_max, a_max = start
    x0 = [math.log(tau), delay / dt] + ([math.log(u_max)] if 'u' in kind else []) + (
        [math.log(a_max)] if 'a' in kind else [])
    step = [0.2, 0.5] + [0.1] * len(kind)
    x, sse = nelder_mead(lambda p: prob.sse(*_params(p, kind, dt, max_delay)), x0, step)
    return _params(x, kind, dt, max_delay), sse


def _binds(prob, params, which, y_peak):
    """Whether limit ``which`` (2: u_max, 3: a_max) changes the modelled output visibly."""
    free = list(params)
    free[which] = math.nan
    diff = np.abs(prob.simulate(*params) - prob.simulate(*free))
    return float(diff.max()) > BIND_FRACTION * y_peak


def _delay_grid(prob, dt, max_delay):
    """(tau, delay) of the best model without limits with delay on the grid k dt <= max_delay."""
    lo, hi = math.log(TAU_RANGE[0]), math.log(TAU_RANGE[1])
    grid = []
    for k in range(int(max_delay / dt) + 1):
        log_tau, sse = golden_min(lambda x: prob.sse(math.exp(x), k * dt), lo, hi, iters=25)
        grid.append((sse, math.exp(log_tau), k * dt))
    _, tau, delay = min(grid)
    return tau, delay


def _check(t, u, y):
    t, u, y = (np.ascontiguousarray(a, dtype=np.float64) for a in (t, u, y))
    if t.ndim != 1 or u.shape != t.shape or y.shape != t.shape:
        raise ValueError(f'fit_channel: t, u and y must have the same shape (n,); got '
                         f'{t.shape}, {u.shape}, {y.shape}')
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(u))) or np.any(np.diff(t) < 0):
        raise ValueError('fit_channel: t and u must be finite, t non-decreasing')
    if np.any(np.isinf(y)) or np.count_nonzero(np.isfinite(y)) < MIN_SAMPLES:
        raise ValueError(f'fit_channel: y needs at least {MIN_SAMPLES} measured (finite) '
                         'samples and no infinities (NaN marks an unmeasured sample)')
    if np.any(np.diff(t[np.isfinite(y)]) <= 0.0):
        raise ValueError('fit_channel: the measured samples need strictly increasing times')
    return t, u, y


def fit_channel(t, u, y, max_delay: float = MAX_DELAY) -> ChannelFit:
    """Fit delay, time constant and saturations of one channel of the velocity loop.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s], non-decreasing: command times, measurement times or both.
    u : array_like, shape (n,)
        Command in force from each sample time on [unit].
    y : array_like, shape (n,)
        Measured output [unit]; NaN where only the command was sampled.
    max_delay : float
        Longest delay searched [s].

    Returns
    -------
    ChannelFit
    """
    t, u, y = _check(t, u, y)
    if not (math.isfinite(max_delay) and max_delay >= 0.0):
        raise ValueError(f'fit_channel: max_delay = {max_delay!r} is out of range; allowed >= 0')
    m = np.isfinite(y)
    tm, ym = t[m], y[m]
    dt = float(np.median(np.diff(tm)))
    ys, _ = local_poly(tm, ym, VEL_HALF, VEL_DEGREE)
    dys, _ = local_poly(tm, ym, VEL_HALF, VEL_DEGREE, deriv=1)
    prob = _Problem(t, u, y, float(np.median(ym[:Y0_SAMPLES])))
    tau0, delay0 = _delay_grid(prob, dt, min(max_delay, 0.25 * (tm[-1] - tm[0])))
    base, sse0 = _fit_kind(prob, '', (tau0, delay0, math.nan, math.nan), dt, max_delay)
    fits = [(sse0, '', base)]
    for kind in ('u', 'a', 'ua'):
        start = _start(prob, kind, base, max(np.max(np.abs(ys)), 1e-9),
                       max(np.max(np.abs(dys)), 1e-9))
        p, sse = _fit_kind(prob, kind, start, dt, max_delay)
        fits.append((sse, kind, p))
    chosen = base
    for sse, kind, p in sorted(fits, key=lambda f: f[0] * (1.0 + LIMIT_GAIN) ** len(f[1])):
        if all(_binds(prob, p, 2 if c == 'u' else 3, np.max(np.abs(ys))) for c in kind):
            chosen = p
            break
    model = prob.simulate(*chosen)
    resid = model - ym
    sst = float(np.sum((ym - ym.mean()) ** 2))
    tau, delay, u_max, a_max = (float(x) for x in chosen)
    return ChannelFit(tau=tau, delay=delay, u_max=u_max, a_max=a_max,
                      r2=1.0 - float(resid @ resid) / sst if sst > 0 else math.nan,
                      rms=float(np.sqrt(np.mean(resid ** 2))), n=int(ym.size), y0=prob.y0,
                      y_peak=float(np.max(np.abs(model))),
                      rate_peak=float(np.max(np.abs(np.diff(model) / np.diff(tm)))),
                      noise=noise_std(tm, ym))

"""Fit the velocity-loop model of :mod:`.velocity_lag` to one channel's command and response.

The fit minimises the simulation (output) error of :func:`~.velocity_lag.simulate_lag`,
which is unbiased under measurement noise, unlike one-step (equation-error) fits:

1. for each delay on a grid of whole sample periods, the time constant by a golden-section
   search on log tau; the best pair starts
2. a Nelder-Mead refinement of (log tau, delay), the model without limits;
3. the same refinement with a velocity saturation, a rate saturation and both, started at
   the best point of a coarse grid below what the data show (the largest smoothed |y|
   reached, the largest smoothed |dy/dt| seen), each grid point with its own tau;
4. every step is done twice, without and with a static gain k (achieved per commanded,
   r = sat(k u(t - d)); a robot turning at 0.3 x its command has k 0.3, not a saturation);
5. the structures are fitted on the record without every HOLD_EVERY-th block of HOLD_BLOCK
   seconds and scored on those (held-out R^2); the lowest held-out error wins, each gain
   or limit costing LIMIT_GAIN, and a part is kept only if it acts (removing it changes
   the modelled output by more than BIND_FRACTION of the output's peak); the chosen
   structure is refitted on the whole record (:mod:`.lagselect`).  Limits not kept are
   NaN: not seen.

Reference: issue 13; L. Ljung, "System Identification", 2nd ed., section 7.3 (output error).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from diffbot_interception.core._jit import JIT_OPTIONS, numba
from diffbot_interception.core.odometry import VEL_DEGREE, VEL_HALF, local_poly, noise_std  # noqa: F401 (lagselect)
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
K_RANGE = (0.02, 50.0)  # static gains searched (achieved per commanded)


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
    k : float
        Static gain (achieved per commanded) [-]; exactly 1 when the fit did not need one.
    r2_holdout : float
        R^2 on the held-out samples of the model fitted without them (the selection's score).
    model : str
        The chosen structure: any of 'k' (gain), 'u' (saturation), 'a' (rate limit); '' the
        plain delayed lag.
    reason : str
        One line on why this structure was chosen.
    candidates : tuple
        (model, (tau, delay, u_max, a_max, k) fitted on the fitting part, held-out R^2) of
        every structure tried, best first.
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
    k: float = 1.0
    r2_holdout: float = math.nan
    model: str = ''
    reason: str = ''
    candidates: tuple = ()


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
    """The data of one channel and the model's sum of squared errors on it.

    ``mask`` (n,) bool, optional: only these samples count (the fitting part of a split);
    the model is always simulated over the whole record, from its first command on.
    """

    def __init__(self, t, u, y, y0, mask=None):
        self.t, self.u = t, u
        keep = np.isfinite(y) if mask is None else np.isfinite(y) & mask
        self.idx = np.flatnonzero(keep)
        self.y = np.ascontiguousarray(y[self.idx])
        self.y0 = y0
        self._out = np.empty_like(t)
        self._k, self._uk = 1.0, u

    def _scaled(self, k):
        if k != self._k:
            self._k, self._uk = k, self.u * k
        return self._uk

    def simulate(self, tau, delay, u_max=math.nan, a_max=math.nan, k=1.0):
        _lag_loop(self.t, self._scaled(k), tau, delay, u_max, a_max, self.y0, self._out)
        return self._out[self.idx]

    def sse(self, tau, delay, u_max=math.nan, a_max=math.nan, k=1.0):
        _lag_loop(self.t, self._scaled(k), tau, delay, u_max, a_max, self.y0, self._out)
        return _squared_error(self._out, self.idx, self.y)

    def sse_best_gain(self, tau, delay):
        """(sse, k) of the unlimited lag with its least-squares static gain k (> 0).

        Exact while y0 is zero (the output is then linear in k); a start otherwise."""
        s = self.simulate(tau, delay)
        ss = float(s @ s)
        k = min(max(float(s @ self.y) / ss, K_RANGE[0]), K_RANGE[1]) if ss > 0 else 1.0
        return self.sse(tau, delay, k=k), k


def _params(p, kind, dt, max_delay):
    """(tau, delay, u_max, a_max, k) from the search vector of model ``kind``: any of
    'k' (static gain), 'u' (velocity saturation), 'a' (rate saturation), in that order."""
    tau = min(max(math.exp(min(p[0], 10.0)), TAU_RANGE[0]), TAU_RANGE[1])
    delay = min(max(p[1] * dt, 0.0), max_delay)
    rest = iter(np.clip(p[2:], -LOG_LIMIT, LOG_LIMIT))
    k = min(max(math.exp(next(rest)), K_RANGE[0]), K_RANGE[1]) if 'k' in kind else 1.0
    u_max = math.exp(next(rest)) if 'u' in kind else math.nan
    a_max = math.exp(next(rest)) if 'a' in kind else math.nan
    return tau, delay, u_max, a_max, k


def _start(prob, kind, base, y_peak, rate_peak):
    """Best (tau, delay, u_max, a_max, k) of a coarse grid of the limits in ``kind``.

    A limit started where it does not bind leaves the error flat in it, and a base fit
    that mimics a rate limit by a longer tau may sit far from the limited optimum: so
    each grid point gets its own tau (golden section, delay and gain of the base fit).
    """
    u_grid = y_peak * U_START if 'u' in kind else [math.nan]
    a_grid = rate_peak * A_START if 'a' in kind else [math.nan]
    lo, hi = math.log(TAU_RANGE[0]), math.log(TAU_RANGE[1])
    best = (math.inf, None)
    k = base[4]
    for u_max in u_grid:
        for a_max in a_grid:
            log_tau, sse = golden_min(
                lambda x: prob.sse(math.exp(x), base[1], u_max, a_max, k), lo, hi, iters=25)  # noqa: B023 (called within this iteration)
            best = min(best, (sse, (math.exp(log_tau), base[1], u_max, a_max, k)),
                       key=lambda b: b[0])
    return best[1]


def _fit_kind(prob, kind, start, dt, max_delay):
    """Nelder-Mead of model ``kind`` from ``start`` (tau, delay, u_max, a_max, k)."""
    tau, delay, u_max, a_max, k = start
    x0 = [math.log(tau), delay / dt] + ([math.log(k)] if 'k' in kind else []) + (
        [math.log(u_max)] if 'u' in kind else []) + ([math.log(a_max)] if 'a' in kind else [])
    step = [0.2, 0.5] + [0.1] * len(kind)
    x, sse = nelder_mead(lambda p: prob.sse(*_params(p, kind, dt, max_delay)), x0, step)
    return _params(x, kind, dt, max_delay), sse


def _binds(prob, params, which, y_peak):
    """Whether part ``which`` (2: u_max, 3: a_max, 4: the gain k) changes the modelled
    output visibly (by more than BIND_FRACTION of the peak)."""
    free = list(params)
    free[which] = 1.0 if which == 4 else math.nan
    diff = np.abs(prob.simulate(*params) - prob.simulate(*free))
    return float(diff.max()) > BIND_FRACTION * y_peak


def _delay_grid(prob, dt, max_delay, gain=False):
    """(tau, delay, k) of the best model without limits, delay on the grid k dt <= max_delay;
    with ``gain`` each tau with its least-squares static gain, else k = 1."""
    lo, hi = math.log(TAU_RANGE[0]), math.log(TAU_RANGE[1])
    grid = []
    for k in range(int(max_delay / dt) + 1):
        def cost(x, d=k * dt):
            return prob.sse_best_gain(math.exp(x), d)[0] if gain else prob.sse(math.exp(x), d)
        log_tau, sse = golden_min(cost, lo, hi, iters=25)
        grid.append((sse, math.exp(log_tau), k * dt))
    _, tau, delay = min(grid)
    return tau, delay, (prob.sse_best_gain(tau, delay)[1] if gain else 1.0)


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

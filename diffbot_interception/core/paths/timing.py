"""Timing a curve: speed limit from curvature, the fastest admissible speed profile, time samples.

The profile is computed on a dense grid of arc length s [m] (shape (N,)) and sampled at a
uniform time step: between two grid points the acceleration is constant, so the time
samples are exact for that piecewise-constant-acceleration profile.

Reference: the classical forward-backward pass of time-optimal path parameterisation
(e.g. Lipp & Boyd, "Minimum-time speed optimisation over a fixed path", 2014, section 2).
"""
from __future__ import annotations

import math

import numpy as np

from diffbot_interception.core.paths.waypoints import PathError

#: fine-grid spacing [m] for the speed profile (coarser only beyond MAX_FINE points)
DS_FINE = 0.01
#: at least this many fine-grid intervals per spline segment
MIN_SUB = 4
MAX_FINE = 500_000
#: a timed path holds at most this many time samples
MAX_SAMPLES = 2_000_000


def curvature_speed_cap(kappa: np.ndarray, v_d: float, max_lateral_accel: float,
                        max_yaw_rate: float = math.inf) -> np.ndarray:
    """Speed limit v_max(s) = min(|v_d|, sqrt(a_lat / |kappa|), w_max / |kappa|) [m/s].

    Parameters
    ----------
    kappa : (N,) curvature [1/m]
    v_d : cruise speed ``scenario.v_d`` [m/s]
    max_lateral_accel : ``path.max_lateral_accel`` a_lat [m/s^2]: |v w| <= a_lat
    max_yaw_rate : ``path.max_yaw_rate`` w_max [rad/s]: |w| <= w_max, so that a hairpin
        (a turn of the path's tangent within a few mm) is crawled through at a bounded turn rate
    """
    with np.errstate(divide='ignore', over='ignore'):
        inv = 1.0 / np.abs(kappa)
    return np.minimum(np.minimum(np.sqrt(max_lateral_accel * inv), max_yaw_rate * inv), abs(v_d))


def speed_profile(s: np.ndarray, v_cap: np.ndarray, v_start: float, max_accel: float) -> np.ndarray:
    """Fastest speed v(s) [m/s] with v <= v_cap, |dv/dt| <= max_accel, v(0) = v_start, v(end) = 0.

    In w = v^2, |dv/dt| <= a is |dw/ds| <= 2 a.  The forward pass
    w_i = min(W_i, w_{i-1} + 2 a (s_i - s_{i-1})) is, in closed form,
    w_i = 2 a s_i + min_{j <= i} (W_j - 2 a s_j), and the backward pass (ending at 0) likewise
    w_i = -2 a s_i + min_{j >= i} (w_j + 2 a s_j): two cumulative minima, no loop.
    If v_start is above what the path allows (a replan at speed), v(0) = v_start still and the
    reference slows at ``max_accel`` until it meets the profile, over the curvature cap if it must
    (harder than max_accel only if the path is shorter than the stopping distance).

    Parameters
    ----------
    s : (N,) increasing arc length from 0 [m]
    v_cap : (N,) speed limit [m/s]
    v_start : speed at s = 0 [m/s], >= 0
    max_accel : ``path.max_accel`` [m/s^2]
    """
    two_a = 2.0 * max_accel
    w_cap = np.square(v_cap)
    w_cap[0] = min(w_cap[0], v_start * v_start)
    w = two_a * s + np.minimum.accumulate(w_cap - two_a * s)
    w[-1] = 0.0
    w = -two_a * s + np.minimum.accumulate((w + two_a * s)[::-1])[::-1]
    if v_start * v_start > w[0]:
        decel = max(two_a, v_start * v_start / s[-1])
        w = np.maximum(w, v_start * v_start - decel * s)
        w[-1] = 0.0
    return np.sqrt(np.maximum(w, 0.0))


def sample_profile(s: np.ndarray, v: np.ndarray, dt: float):
    """The profile v(s) sampled uniformly in time from t = 0 [s] at step ``dt`` [s].

    Between grid points the acceleration is constant, a_i = (v_{i+1}^2 - v_i^2) / (2 ds_i),
    and the time taken is ds_i / mean(v_i, v_{i+1}).  Returns (tau (m,) [s], s (m,) [m],
    v (m,) [m/s], dv/dt (m,) [m/s^2], t_end [s]); the last sample is the first at or after
    t_end, where the path ends: s = s[-1], v = 0, dv = 0 from there on.
    """
    ds = np.diff(s)
    dt_grid = 2.0 * ds / np.maximum(v[:-1] + v[1:], 1e-300)
    t_grid = np.concatenate(([0.0], np.cumsum(dt_grid)))
    t_end = float(t_grid[-1])
    m = int(math.ceil(t_end / dt - 1e-9)) + 1
    if m > MAX_SAMPLES:
        raise PathError(f'the path takes {t_end:.6g} s: {m} samples at dt = {dt:g} s exceed '
                        f'{MAX_SAMPLES}; raise dt or shorten the path')
    tau = np.arange(m) * dt
    i = np.clip(np.searchsorted(t_grid, tau, side='right') - 1, 0, ds.shape[0] - 1)
    acc = np.where(ds > 0.0, (v[1:] ** 2 - v[:-1] ** 2) / (2.0 * np.where(ds > 0.0, ds, 1.0)), 0.0)
    r = np.clip(tau - t_grid[i], 0.0, dt_grid[i])
    v_t = np.maximum(v[i] + acc[i] * r, 0.0)
    s_t = np.minimum(s[i] + v[i] * r + 0.5 * acc[i] * r * r, s[-1])
    a_t = acc[i].copy()
    after = tau >= t_end
    v_t[after], s_t[after], a_t[after] = 0.0, s[-1], 0.0
    return tau, s_t, v_t, a_t, t_end


def fine_parameters(u_knots: np.ndarray) -> np.ndarray:
    """Dense, increasing spline parameters (N,) [m]: every segment cut into
    max(MIN_SUB, ceil(h / DS_FINE)) equal parts (DS_FINE widened to keep N <= MAX_FINE)."""
    h = np.diff(u_knots)
    step = max(DS_FINE, float(u_knots[-1] - u_knots[0]) / MAX_FINE)
    n_sub = np.maximum(MIN_SUB, np.ceil(h / step)).astype(np.int64)
    seg = np.repeat(np.arange(h.shape[0]), n_sub)
    k = np.arange(seg.shape[0]) - np.repeat(np.cumsum(n_sub) - n_sub, n_sub)
    return np.concatenate((u_knots[seg] + h[seg] * (k / n_sub[seg]), u_knots[-1:]))


def arc_length(u: np.ndarray, speed, speed_mid) -> np.ndarray:
    """Arc length s(u) (N,) [m] from |r'(u)| at the grid ``speed`` and midpoints ``speed_mid``
    (N-1,), by Simpson's rule on each interval; s(u_0) = 0."""
    ds = np.diff(u) / 6.0 * (speed[:-1] + 4.0 * speed_mid + speed[1:])
    return np.concatenate(([0.0], np.cumsum(ds)))

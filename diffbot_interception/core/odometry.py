"""Odometry as a sensor: rate, timing jitter, pose noise and velocities from the pose.

All arrays are one recording's samples: ``t`` (n,) [s], increasing, possibly non-uniform;
``x``, ``y`` (n,) [m]; ``theta`` (n,) [rad] (wrapped or not).  The smoother is a local
polynomial least-squares fit on the actual sample times (Savitzky-Golay generalised to
non-uniform sampling), evaluated at each sample, with the window shifted inward at the
ends.

Reference: issue 13 (odometry rate and noise for ``diffbot identify``); A. Savitzky and
M. J. E. Golay, "Smoothing and differentiation of data by simplified least squares
procedures", Analytical Chemistry 36 (1964).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

NOISE_HALF, NOISE_DEGREE = 4, 3  # 9-sample cubic fits: residuals are the pose noise
VEL_HALF, VEL_DEGREE = 2, 2  # 5-sample quadratic fits: derivatives are the velocities
MAD_TO_STD = 1.4826  # std of a Gaussian per median absolute deviation


def local_poly(t, y, half: int, degree: int, deriv: int = 0):
    """Local polynomial fit of ``y`` on the 2 half + 1 samples around each sample.

    Parameters
    ----------
    t, y : array_like, shape (n,)
        Sample times [s] (increasing) and values [unit]; n >= degree + 1.
    half : int
        Half-width of the window [samples]; the window has min(n, 2 half + 1) samples.
    degree : int
        Polynomial degree, >= deriv.
    deriv : int
        0 for the fitted value [unit], 1 for its derivative [unit/s].

    Returns
    -------
    fit : ndarray, shape (n,)
        The fitted value or derivative at each sample time.
    leverage : ndarray, shape (n,)
        The hat-matrix diagonal of each sample in its own fit, in [0, 1]: the residual
        of white noise of std sigma has std sigma sqrt(1 - leverage).
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    n = t.size
    width = min(n, 2 * half + 1)
    if width < degree + 1 or deriv > degree:
        raise ValueError(f'local_poly: {n} samples cannot take a degree-{degree} fit')
    start = np.clip(np.arange(n) - half, 0, n - width)
    idx = start[:, None] + np.arange(width)
    scale = float(np.median(np.diff(t))) if n > 1 else 1.0
    z = (t[idx] - t[:, None]) / scale  # (n, width), 0 at the evaluated sample
    vander = z[..., None] ** np.arange(degree + 1)  # (n, width, degree + 1)
    gram = np.einsum('nwi,nwj->nij', vander, vander)
    rhs = np.einsum('nwi,nw->ni', vander, y[idx])
    coef = np.linalg.solve(gram, rhs[..., None])[..., 0]
    leverage = np.linalg.inv(gram)[:, 0, 0]  # row of the evaluated sample is [1, 0, ...]
    return coef[:, deriv] / scale ** deriv, leverage


def noise_std(t, y) -> float:
    """Robust white-noise std [unit] of ``y``: MAD of the local cubic fit's residuals.

    Each residual is divided by sqrt(1 - leverage) so that it has the noise's std; the
    median absolute value ignores the few samples where the motion itself is not cubic
    over the window (the start of a step).
    """
    fit, lev = local_poly(t, y, NOISE_HALF, NOISE_DEGREE)
    resid = (np.asarray(y, dtype=np.float64) - fit) / np.sqrt(np.maximum(1.0 - lev, 1e-12))
    return float(MAD_TO_STD * np.median(np.abs(resid)))


def pose_velocities(t, x, y, theta):
    """Body velocities (v [m/s], omega [rad/s]), each shape (n,), from a pose sequence.

    v = dx/dt cos(theta) + dy/dt sin(theta) (negative when driving backwards),
    omega = d theta/dt, the derivatives of local quadratic fits over 5 samples.
    """
    th = np.unwrap(np.asarray(theta, dtype=np.float64))
    dx, _ = local_poly(t, x, VEL_HALF, VEL_DEGREE, deriv=1)
    dy, _ = local_poly(t, y, VEL_HALF, VEL_DEGREE, deriv=1)
    w, _ = local_poly(t, th, VEL_HALF, VEL_DEGREE, deriv=1)
    th_s, _ = local_poly(t, th, VEL_HALF, VEL_DEGREE)
    return dx * np.cos(th_s) + dy * np.sin(th_s), w


@dataclass(frozen=True, eq=False)
class OdometryStats:
    """What the odometry is as a sensor.

    Attributes
    ----------
    rate : float
        1 / period [Hz].
    period : float
        Median sample period [s].
    jitter : float
        Standard deviation of the sample periods [s].
    max_gap : float
        Longest sample period [s].
    noise_x, noise_y, noise_theta : float
        White-noise std of x [m], y [m] and theta [rad].
    noise_xy : float
        sqrt((noise_x^2 + noise_y^2) / 2) [m], the per-axis position noise.
    v, w : ndarray, shape (n,)
        Velocities from the pose [m/s], [rad/s] (:func:`pose_velocities`).
    """

    rate: float
    period: float
    jitter: float
    max_gap: float
    noise_x: float
    noise_y: float
    noise_theta: float
    noise_xy: float
    v: np.ndarray
    w: np.ndarray


def odometry_stats(t_odom, x, y, theta) -> OdometryStats:
    """Rate, jitter, noise and pose velocities of an odometry record.

    Parameters
    ----------
    t_odom : array_like, shape (n,)
        Sample times [s], strictly increasing, n >= 2 NOISE_HALF + 1.
    x, y : array_like, shape (n,)
        Position [m].
    theta : array_like, shape (n,)
        Heading [rad], unwrapped here.

    Returns
    -------
    OdometryStats
    """
    t = np.asarray(t_odom, dtype=np.float64)
    arrays = {'x': x, 'y': y, 'theta': theta}
    n_min = 2 * NOISE_HALF + 1
    if t.ndim != 1 or t.size < n_min:
        raise ValueError(f'odometry_stats: t_odom must have shape (n,) with n >= {n_min}; '
                         f'got {t.shape}')
    for name, a in arrays.items():
        a = np.asarray(a, dtype=np.float64)
        if a.shape != t.shape or not np.all(np.isfinite(a)):
            raise ValueError(f'odometry_stats: {name} must be finite with shape {t.shape}')
    periods = np.diff(t)
    if not np.all(np.isfinite(t)) or np.any(periods <= 0.0):
        raise ValueError('odometry_stats: t_odom must be finite and strictly increasing')
    period = float(np.median(periods))
    nx, ny = noise_std(t, x), noise_std(t, y)
    v, w = pose_velocities(t, x, y, theta)
    return OdometryStats(rate=1.0 / period, period=period, jitter=float(np.std(periods)),
                         max_gap=float(periods.max()), noise_x=nx, noise_y=ny,
                         noise_theta=noise_std(t, np.unwrap(np.asarray(theta, float))),
                         noise_xy=math.sqrt(0.5 * (nx * nx + ny * ny)), v=v, w=w)

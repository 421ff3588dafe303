"""C2 cubic spline through planar points in chord length, and its differential geometry.

Each coordinate is a cubic spline in the chord-length parameter u [m] (u_0 = 0,
u_{i+1} - u_i = |p_{i+1} - p_i|) with de Boor's not-a-knot end conditions, so position,
heading and curvature are continuous along the whole curve; two points give the straight
line, three the parabola through them.  The knot slopes solve the tridiagonal system of
``scipy.interpolate.CubicSpline(bc_type='not-a-knot')`` (scipy is not a dependency).

Shapes: ``u`` (n,) parameters; positions and derivatives ``(n, 2)``; curvature (n,).

Reference: C. de Boor, *A Practical Guide to Splines* (1978), ch. IV.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PlanarSpline:
    """p(u) = sum_k coef[j, k] (u - u_j)^k on [u_j, u_{j+1}], u in [0, length] [m]."""

    u: np.ndarray     #: (K,) knot parameters [m]
    coef: np.ndarray  #: (K-1, 4, 2) coefficients, ascending powers, columns x, y

    @property
    def length(self) -> float:
        """Total chord length u_K [m] (the arc length is a little longer)."""
        return float(self.u[-1])


def _solve_tridiagonal(lower, diag, upper, rhs):
    """Thomas algorithm: row i is lower[i] m[i-1] + diag[i] m[i] + upper[i] m[i+1] = rhs[i]."""
    n = len(diag)
    cp = [0.0] * n
    dp = [(0.0, 0.0)] * n
    cp[0] = upper[0] / diag[0]
    dp[0] = (rhs[0][0] / diag[0], rhs[0][1] / diag[0])
    for i in range(1, n):
        den = diag[i] - lower[i] * cp[i - 1]
        cp[i] = upper[i] / den
        dp[i] = ((rhs[i][0] - lower[i] * dp[i - 1][0]) / den, (rhs[i][1] - lower[i] * dp[i - 1][1]) / den)
    out = np.empty((n, 2))
    out[-1] = dp[-1]
    for i in range(n - 2, -1, -1):
        out[i, 0] = dp[i][0] - cp[i] * out[i + 1, 0]
        out[i, 1] = dp[i][1] - cp[i] * out[i + 1, 1]
    return out


def knot_slopes(u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Slopes dy/du ``(K, 2)`` at the knots of the not-a-knot cubic spline through (u, y)."""
    h = np.diff(u)
    delta = np.diff(y, axis=0) / h[:, None]
    k = u.shape[0]
    if k == 2:
        return np.vstack((delta[0], delta[0]))
    if k == 3:  # the parabola through the three points
        curv = (delta[1] - delta[0]) / (h[0] + h[1])
        return np.vstack((delta[0] - h[0] * curv, delta[0] + h[0] * curv, delta[1] + h[1] * curv))
    lower, diag, upper = np.zeros(k), np.zeros(k), np.zeros(k)
    rhs = np.zeros((k, 2))
    diag[1:-1] = 2.0 * (h[:-1] + h[1:])
    upper[1:-1] = h[:-1]
    lower[1:-1] = h[1:]
    rhs[1:-1] = 3.0 * (h[1:, None] * delta[:-1] + h[:-1, None] * delta[1:])
    d = h[0] + h[1]
    diag[0], upper[0] = h[1], d
    rhs[0] = ((h[0] + 2.0 * d) * h[1] * delta[0] + h[0] ** 2 * delta[1]) / d
    d = h[-1] + h[-2]
    diag[-1], lower[-1] = h[-2], d
    rhs[-1] = (h[-1] ** 2 * delta[-2] + (2.0 * d + h[-1]) * h[-2] * delta[-1]) / d
    return _solve_tridiagonal(lower.tolist(), diag.tolist(), upper.tolist(), rhs.tolist())


def fit_spline(points: np.ndarray) -> PlanarSpline:
    """Not-a-knot cubic spline through ``points`` (K >= 2 distinct consecutive rows; x, y used)."""
    xy = np.ascontiguousarray(points[:, :2], dtype=np.float64)
    h = np.hypot(*np.diff(xy, axis=0).T)
    u = np.concatenate(([0.0], np.cumsum(h)))
    m = knot_slopes(u, xy)
    delta = np.diff(xy, axis=0) / h[:, None]
    c2 = (3.0 * delta - 2.0 * m[:-1] - m[1:]) / h[:, None]
    c3 = (m[:-1] + m[1:] - 2.0 * delta) / (h * h)[:, None]
    return PlanarSpline(u, np.stack((xy[:-1], m[:-1], c2, c3), axis=1))


def spline_eval(sp: PlanarSpline, u) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Position [m] and first, second, third derivatives in u at parameters ``u`` (n,).

    Returns four ``(n, 2)`` arrays; u outside [0, length] extrapolates the end pieces.
    """
    u = np.asarray(u, dtype=np.float64)
    j = np.clip(np.searchsorted(sp.u, u, side='right') - 1, 0, sp.u.shape[0] - 2)
    tau = (u - sp.u[j])[:, None]
    c0, c1, c2, c3 = (sp.coef[j, k] for k in range(4))
    pos = c0 + tau * (c1 + tau * (c2 + tau * c3))
    d1 = c1 + tau * (2.0 * c2 + 3.0 * tau * c3)
    d2 = 2.0 * c2 + 6.0 * tau * c3
    return pos, d1, d2, 6.0 * c3


def tangent_heading(d1: np.ndarray) -> np.ndarray:
    """Heading of the tangent, atan2(y', x') [rad] in [-pi, pi], from ``d1`` (n, 2)."""
    return np.arctan2(d1[:, 1], d1[:, 0])


def curvature(d1: np.ndarray, d2: np.ndarray) -> np.ndarray:
    """Signed curvature kappa = (x' y'' - y' x'') / |r'|^3 [1/m] (left turns positive)."""
    speed = np.maximum(np.hypot(d1[:, 0], d1[:, 1]), 1e-12)
    return (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed ** 3


def curvature_rate(d1: np.ndarray, d2: np.ndarray, d3: np.ndarray) -> np.ndarray:
    """d kappa / d s [1/m^2], the derivative of :func:`curvature` along the arc length s.

    With c = x' y'' - y' x'', q = |r'|: dkappa/du = (x' y''' - y' x''') / q^3 - 3 c r'.r'' / q^5,
    and ds/du = q.
    """
    speed = np.maximum(np.hypot(d1[:, 0], d1[:, 1]), 1e-12)
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    dot = d1[:, 0] * d2[:, 0] + d1[:, 1] * d2[:, 1]
    dcross = d1[:, 0] * d3[:, 1] - d1[:, 1] * d3[:, 0]
    return (dcross / speed ** 3 - 3.0 * cross * dot / speed ** 5) / speed

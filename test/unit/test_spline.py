"""The path's spline (core/spline.py) against a dense solve of its defining conditions,
the parabola and line it must reduce to, and finite differences of its curvature."""
import math

import numpy as np
import pytest

from diffbot_interception.core.paths.spline import curvature, curvature_rate, fit_spline, spline_eval
from diffbot_interception.core.paths.timed import lemniscate


def dense_not_a_knot(u, y):
    """Coefficients (K-1, 4) of the not-a-knot cubic spline from its 4(K-1) conditions, dense."""
    k = u.shape[0] - 1
    a = np.zeros((4 * k, 4 * k))
    b = np.zeros(4 * k)
    row = 0

    def poly(j, h, der):  # row of d^der/du^der of piece j at offset h
        out = np.zeros(4 * k)
        for p in range(der, 4):
            out[4 * j + p] = math.factorial(p) / math.factorial(p - der) * h ** (p - der)
        return out
    for j in range(k):
        h = u[j + 1] - u[j]
        a[row], b[row] = poly(j, 0.0, 0), y[j]
        a[row + 1], b[row + 1] = poly(j, h, 0), y[j + 1]
        row += 2
    for j in range(k - 1):
        h = u[j + 1] - u[j]
        for der in (1, 2):
            a[row] = poly(j, h, der) - poly(j + 1, 0.0, der)
            row += 1
    for j in (0, k - 2):
        a[row] = poly(j, u[j + 1] - u[j], 3) - poly(j + 1, 0.0, 3)
        row += 1
    return np.linalg.solve(a, b).reshape(k, 4)


# --- spline --------------------------------------------------------------------------------

@pytest.mark.parametrize('n', [4, 5, 9, 30])
def test_spline_equals_dense_solve_of_its_conditions(n):
    rng = np.random.default_rng(n)
    pts = np.cumsum(rng.uniform(0.1, 1.0, (n, 2)) * rng.choice([-1, 1], (n, 2)), axis=0)
    sp = fit_spline(pts)
    u = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))))
    np.testing.assert_allclose(sp.u, u, rtol=1e-14)
    for c in range(2):
        np.testing.assert_allclose(sp.coef[:, :, c], dense_not_a_knot(u, pts[:, c]), rtol=1e-9, atol=1e-9)


def test_spline_through_three_points_is_the_parabola_and_two_the_line():
    pts = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])
    sp = fit_spline(pts)
    uu = np.linspace(0.0, sp.length, 50)
    d3 = spline_eval(sp, uu)[3]
    assert np.allclose(d3, 0.0, atol=1e-12)  # one quadratic in u for both coordinates
    np.testing.assert_allclose(spline_eval(sp, sp.u)[0], pts, atol=1e-12)
    line = fit_spline(np.array([[0.0, 0.0], [3.0, 4.0]]))
    p, d1, d2, _ = spline_eval(line, np.array([0.0, 2.5, 5.0]))
    np.testing.assert_allclose(p, [[0, 0], [1.5, 2.0], [3, 4]], atol=1e-12)
    np.testing.assert_allclose(d1, [[0.6, 0.8]] * 3, atol=1e-12)
    assert np.abs(d2).max() < 1e-12


def test_curvature_rate_is_the_derivative_of_curvature_along_s():
    sp = fit_spline(lemniscate(2.0, 60))
    u = np.linspace(0.3, sp.length - 0.3, 4001)
    _, d1, d2, d3 = spline_eval(sp, u)
    kappa, rate = curvature(d1, d2), curvature_rate(d1, d2, d3)
    ds = np.hypot(*d1.T) * (u[1] - u[0])
    fd = np.gradient(kappa) / ds
    knots = np.min(np.abs(u[:, None] - sp.u[None]), axis=1) < 3 * (u[1] - u[0])  # rate jumps there
    np.testing.assert_allclose(fd[~knots][1:-1], rate[~knots][1:-1], atol=2e-3 * np.abs(rate).max())

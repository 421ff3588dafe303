"""The spline through a path's waypoints on a dense grid of arc length, with its cusps.

The grid (:func:`.path_timing.fine_parameters`) is refined where the tangent turns by more
than ``MAX_TURN`` between neighbouring points, so that the speed limit of a tight turn or a
hairpin is seen wherever it binds.

A cusp is where the path retraces itself (waypoints that go out and back along a line, as a
planner's reversing manoeuvre): r'(u) passes through 0 and the tangent flips.  It is found by
bisection between two nodes whose tangents differ by more than 90 degrees and added to the
grid; the speed limit there is 0 and the path after it is driven the other way round (the
robot stops and backs up, keeping its heading), so the heading stays continuous.  A reversal
where r' does not vanish is a hairpin, turned through at the speed limit.  A reversal within
the first or last half grid interval is the spline overshooting its end (waypoints that turn
back right after the start): that piece, a few mm at most, is trimmed off.

Shapes: N grid points; ``u``, ``s``, ``cap`` (N,); ``xy`` (N, 2); ``direction`` (N-1,), +1 or
-1 per grid interval (+1: facing along the path).
"""
from __future__ import annotations

import math

import numpy as np

from diffbot_interception.core.paths.spline import PlanarSpline, curvature, fit_spline, spline_eval
from diffbot_interception.core.paths.timing import MAX_FINE, arc_length, curvature_speed_cap, fine_parameters

MAX_TURN = 0.01    #: grid intervals turning more than this [rad] are split (up to REFINE_ROUNDS)
REFINE_ROUNDS = 8  #: each splits an interval in 8: 8^8 covers hairpins down to ~1e-9 of a step
CUSP_SPEED = 1e-9  #: |r'| below this at a reversal (|r'| ~ 1 in chord length) is a cusp
_BISECTIONS = 60


def _unit(d1: np.ndarray) -> np.ndarray:
    return d1 / np.maximum(np.hypot(d1[:, 0], d1[:, 1]), 1e-300)[:, None]


def find_reversals(sp: PlanarSpline, u: np.ndarray):
    """Where the path reverses along grid parameters ``u`` (N,): (u_rev, at_start, at_end).

    Between two neighbouring nodes (the ends of ``u`` and the middles of its intervals) whose
    tangents differ by more than 90 degrees the path reverses once, taken at the u where
    r'(u) . t_before = 0 (exactly where r' = 0 if the path retraces a line).  ``at_start`` /
    ``at_end`` flag a reversal within the first / last half interval.
    """
    nodes = np.concatenate((u[:1], 0.5 * (u[:-1] + u[1:]), u[-1:]))
    tan = _unit(spline_eval(sp, nodes)[1])
    rev = np.flatnonzero(np.sum(tan[:-1] * tan[1:], axis=1) < 0.0)
    lo, hi, t0 = nodes[rev], nodes[rev + 1], tan[rev]
    for _ in range(_BISECTIONS):
        half = 0.5 * (lo + hi)
        ahead = np.sum(spline_eval(sp, half)[1] * t0, axis=1) > 0.0
        lo, hi = np.where(ahead, half, lo), np.where(ahead, hi, half)
    return 0.5 * (lo + hi), rev == 0, rev == nodes.shape[0] - 2


def _trim_ends(u: np.ndarray, u_rev, at_start, at_end) -> np.ndarray:
    """Grid ``u`` without the piece before a reversal at the start and after one at the end."""
    if at_start.any():
        u = np.concatenate(([u_rev[at_start][0]], u[u > u_rev[at_start][0]]))
    if at_end.any():
        u = np.concatenate((u[u < u_rev[at_end][-1]], [u_rev[at_end][-1]]))
    return u


def _refine(sp: PlanarSpline, u: np.ndarray, cusps: np.ndarray) -> np.ndarray:
    """Split grid intervals turning more than MAX_TURN, except those holding a cusp."""
    for _ in range(REFINE_ROUNDS):
        tan = _unit(spline_eval(sp, u)[1])
        bad = np.sum(tan[:-1] * tan[1:], axis=1) < math.cos(MAX_TURN)
        bad[np.clip(np.searchsorted(u, cusps) - 1, 0, u.shape[0] - 2)] = False
        i = np.flatnonzero(bad)
        if i.size == 0 or u.shape[0] + 7 * i.size > 2 * MAX_FINE:
            break
        split = u[i, None] + np.diff(u)[i, None] * (np.arange(1, 8) / 8.0)
        u = np.union1d(u, split.ravel())
    return u


def _with_cusps(u: np.ndarray, u_cusp: np.ndarray):
    """Grid ``u`` with the cusps added (one within 1e-9 m of a grid point is that point)
    and the cusps' indices in it (interior points only)."""
    j = np.clip(np.searchsorted(u, u_cusp), 1, u.shape[0] - 1)
    snap = np.where(u[j] - u_cusp < 1e-9, j, np.where(u_cusp - u[j - 1] < 1e-9, j - 1, -1))
    at = np.where(snap >= 0, u[np.maximum(snap, 0)], u_cusp)
    grid = np.unique(np.concatenate((u, at)))
    index = np.searchsorted(grid, at)
    return grid, index[(index > 0) & (index < grid.shape[0] - 1)]


class PathCurve:
    """Spline through cleaned waypoints ``(K, 2|3)`` sampled on its refined grid, cusps included.

    Attributes: ``spline``; ``u``, ``s`` [m], ``xy`` [m], ``cap`` [m/s] (the speed limit of
    :func:`.path_timing.curvature_speed_cap`, 0 at cusps); ``direction`` (N-1,); ``cusps``
    (grid indices); ``hairpins`` (k, 2) [m] where the path turns back without stopping;
    ``trimmed`` [m], the length of end overshoots cut off (almost always 0).
    """

    def __init__(self, points: np.ndarray, v_d: float, max_lateral_accel: float,
                 max_yaw_rate: float = math.inf):
        self.spline = sp = fit_spline(points)
        u = fine_parameters(sp.u)
        u_rev, at_start, at_end = find_reversals(sp, u)
        trimmed = _trim_ends(u, u_rev, at_start, at_end)
        self.trimmed = float(trimmed[0] - u[0] + u[-1] - trimmed[-1])
        inner = u_rev[~(at_start | at_end)]
        exact = np.hypot(*spline_eval(sp, inner)[1].T) < CUSP_SPEED
        self.hairpins = spline_eval(sp, inner[~exact])[0]
        u, self.cusps = _with_cusps(_refine(sp, trimmed, inner[exact]), inner[exact])
        self.u = u
        pos, d1, d2, _ = spline_eval(sp, u)
        self._mid_d1 = spline_eval(sp, 0.5 * (u[:-1] + u[1:]))[1]
        self.s = arc_length(u, np.hypot(*d1.T), np.hypot(*self._mid_d1.T))
        self.xy = pos
        self.cap = curvature_speed_cap(curvature(d1, d2), v_d, max_lateral_accel, max_yaw_rate)
        self.cap[self.cusps] = 0.0
        flips = np.zeros(u.shape[0] - 1, dtype=np.int64)
        flips[self.cusps] = 1
        self.direction = np.where(np.cumsum(flips) % 2 == 0, 1.0, -1.0)

    def at(self, s: np.ndarray):
        """Position, derivatives in u ((n, 2) each) and direction (n,) at arc lengths ``s`` [m].

        At a cusp (r' = 0) the tangent is taken from the middle of the grid interval.
        """
        i = np.clip(np.searchsorted(self.s, s, side='right') - 1, 0, self.s.shape[0] - 2)
        pos, d1, d2, d3 = spline_eval(self.spline, np.interp(s, self.s, self.u))
        flat = np.hypot(d1[:, 0], d1[:, 1]) < 1e-9
        d1[flat] = self._mid_d1[i[flat]]
        return pos, d1, d2, d3, self.direction[i]

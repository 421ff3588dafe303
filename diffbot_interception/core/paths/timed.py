"""A planner's path (or a file of waypoints) as a timed reference: pose, twist and derivatives at t.

``build_timed_path`` fits a C2 cubic spline through the waypoints (:mod:`.spline`), times it
along the arc length at the cruise speed |``scenario.v_d``|, capped by curvature
(``path.max_lateral_accel``) and ramped up from ``v_start`` and down to 0 at the end with
|dv/dt| <= ``path.max_accel`` (:mod:`.path_timing`), and samples it uniformly in time.
:func:`pack_path` flattens it for the numba kernel :func:`path_state`, which the reference node
and the batch simulator both evaluate.  After its end the reference holds the last pose at zero
twist.  A negative v_d drives the path backwards: the robot moves along the path as for |v_d|
but faces the other way (theta = tangent + pi, v < 0).  Where the path itself reverses (a cusp,
:mod:`.curve`) the reference stops and goes on in the other direction, keeping its heading.

Defaults: ``path.max_lateral_accel`` 1.0 m/s^2, ``path.max_accel`` 0.5 m/s^2,
``path.max_yaw_rate`` 2.0 rad/s.
Reference: DESIGN.md section 4 ("The reference comes from ... a nav_msgs/Path"); issue 11.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from diffbot_interception.core._jit import kernel
from diffbot_interception.core.angles import wrap_angle
from diffbot_interception.core.paths.curve import PathCurve
from diffbot_interception.core.paths.spline import curvature, curvature_rate, tangent_heading
from diffbot_interception.core.paths.timing import sample_profile, speed_profile
from diffbot_interception.core.paths.waypoints import (  # noqa: F401  (re-exported: the path API is this module)
    PathError,
    clean_waypoints,
    lemniscate,
    read_waypoints,
    rounded_rectangle,
    thin_waypoints,
)

MAX_LATERAL_ACCEL = 1.0  #: default ``path.max_lateral_accel`` [m/s^2]
MAX_ACCEL = 0.5          #: default ``path.max_accel`` [m/s^2]
MAX_YAW_RATE = 2.0       #: default ``path.max_yaw_rate`` [rad/s]
HEADER = 3               #: packed vector: [dt, m, t0], then m rows of COLUMNS
COLUMNS = 7              #: x, y, theta, v, w, dv, dw
_SNAP = 1e-9             #: (t - t0) / dt this close to an integer is that sample


@dataclass(frozen=True, eq=False)
class TimedPath:
    """A path timed as a reference; arrays (m,) sampled at t = t0 + k dt (read-only).

    x, y [m]; theta [rad] (wrapped); v [m/s]; w [rad/s]; dv [m/s^2]; dw [rad/s^2]; s [m] arc
    length from this path's start.  ``t_end`` [s] is when it reaches its end (t[-1] is the first
    sample at or after it); ``final_pose`` (x, y, theta) is held after that.  ``curve`` (k, 2)
    is the timed curve densely sampled in arc length (for :func:`path_error` and figures).
    ``length`` [m] is its arc length; the limits it was timed with are kept for :func:`replan`;
    ``warnings`` holds one line per thing done to the input (rows dropped, knots thinned,
    cusps, hairpins, an over-fast start).
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    w: np.ndarray
    dv: np.ndarray
    dw: np.ndarray
    s: np.ndarray
    final_pose: np.ndarray
    curve: np.ndarray
    dt: float
    t0: float
    t_end: float
    length: float
    v_d: float
    max_lateral_accel: float
    max_accel: float
    max_yaw_rate: float
    warnings: tuple = field(default=())


def _require(name: str, value, unit: str, rule: str, ok) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise PathError(f'{name} must be a number {rule} [{unit}], got {value!r}') from None
    if not (math.isfinite(value) and ok(value)):
        raise PathError(f'{name} must be {rule} [{unit}], got {value!r}')
    return value


def _check_limits(v_d, max_lateral_accel, max_accel, max_yaw_rate, dt):
    """(v_d, a_lat, a_max, w_max, dt) as floats, each checked; w_max may be inf (no limit)."""
    if not (isinstance(max_yaw_rate, float) and max_yaw_rate == math.inf):
        max_yaw_rate = _require('path.max_yaw_rate', max_yaw_rate, 'rad/s', '> 0 (or inf: none)', lambda x: x > 0)
    return (_require('scenario.v_d', v_d, 'm/s', 'finite and nonzero (negative: backwards)', lambda x: x != 0),
            _require('path.max_lateral_accel', max_lateral_accel, 'm/s^2', '> 0', lambda x: x > 0),
            _require('path.max_accel', max_accel, 'm/s^2', '> 0', lambda x: x > 0),
            max_yaw_rate, _require('dt', dt, 's', '> 0', lambda x: x > 0))


def _prepare(points, v_d, max_lateral_accel, max_yaw_rate):
    pts, warnings = clean_waypoints(points)
    knots = thin_waypoints(pts)
    if knots.shape[0] < pts.shape[0]:
        warnings.append(f'thinned {pts.shape[0]} waypoints to {knots.shape[0]} spline knots')
    curve = PathCurve(knots, v_d, max_lateral_accel, max_yaw_rate)
    if curve.cusps.size:
        x, y = curve.xy[curve.cusps[0]]
        warnings.append(f'the path reverses {curve.cusps.size} times (first at ({x:.3g}, {y:.3g}) m): '
                        f'the reference stops there and goes on facing the same way')
    if curve.trimmed > 0.0:
        warnings.append(f'the spline overshoots an end backwards: {curve.trimmed:.3g} m trimmed off')
    if curve.hairpins.shape[0]:
        x, y = curve.hairpins[0]
        warnings.append(f'the path turns back in a hairpin {curve.hairpins.shape[0]} times (first near '
                        f'({x:.3g}, {y:.3g}) m): the reference crawls round it at path.max_yaw_rate')
    return curve, warnings


def _time_curve(curve: PathCurve, i0, limits, v_start, t0, warnings):
    """Time the curve from fine-grid index i0 on; see :func:`build_timed_path`."""
    v_d, max_lateral_accel, max_accel, max_yaw_rate, dt = limits
    s = curve.s[i0:] - curve.s[i0]
    if v_start > curve.cap[i0] * (1 + 1e-9):
        warnings.append(f'start speed {v_start:.3g} m/s exceeds the path\'s limit {curve.cap[i0]:.3g} m/s '
                        f'there: slowing at path.max_accel')
    v_grid = speed_profile(s, curve.cap[i0:].copy(), v_start, max_accel)
    tau, s_t, v, dv, t_end = sample_profile(s, v_grid, dt)
    pos, d1, d2, d3, direction = curve.at(s_t + curve.s[i0])
    kappa = curvature(d1, d2)
    w = kappa * v
    dw = curvature_rate(d1, d2, d3) * v * v + kappa * dv
    direction = direction * math.copysign(1.0, v_d)
    theta = np.where(direction > 0, tangent_heading(d1), tangent_heading(-d1))
    v, dv = direction * v, direction * dv
    arrays = dict(t=t0 + tau, x=pos[:, 0], y=pos[:, 1], theta=theta, v=v, w=w, dv=dv, dw=dw, s=s_t,
                  final_pose=np.array([pos[-1, 0], pos[-1, 1], theta[-1]]), curve=curve.xy[i0:].copy())
    for a in arrays.values():
        a.flags.writeable = False
    return TimedPath(**arrays, dt=dt, t0=float(t0), t_end=float(t0) + t_end, length=float(s[-1]), v_d=v_d,
                     max_lateral_accel=max_lateral_accel, max_accel=max_accel, max_yaw_rate=max_yaw_rate,
                     warnings=tuple(warnings))


def build_timed_path(points, v_d: float, max_lateral_accel: float = MAX_LATERAL_ACCEL,
                     max_accel: float = MAX_ACCEL, dt: float = 0.001, v_start: float = 0.0,
                     t0: float = 0.0, max_yaw_rate: float = MAX_YAW_RATE) -> TimedPath:
    """Waypoints ``(n, 2)`` or ``(n, 3)`` [m] as a reference timed at ``dt`` [s] from ``t0`` [s].

    The points are cleaned (:func:`clean_waypoints`; its warnings go to ``TimedPath.warnings``)
    and thinned to a bounded number of knots; a not-a-knot cubic spline in chord length runs
    through them (heading and curvature continuous); the speed is
    v(s) <= min(|v_d|, sqrt(max_lateral_accel / |kappa|), max_yaw_rate / |kappa|), |dv/dt| <= max_accel, from
    ``v_start`` [m/s] to 0 at the end; heading from the tangent, w = kappa |v|,
    dw = dkappa/ds v^2 + kappa d|v|/dt.

    Parameters
    ----------
    v_d : ``scenario.v_d`` [m/s], nonzero; negative drives the path backwards (theta flipped)
    max_lateral_accel : ``path.max_lateral_accel`` [m/s^2] > 0
    max_accel : ``path.max_accel`` [m/s^2] > 0
    dt : sample step [s] > 0 (the control period ``scenario.dt_control`` in the simulator)
    v_start : speed at the start [m/s] >= 0
    t0 : time of the first sample [s]
    max_yaw_rate : ``path.max_yaw_rate`` [rad/s] > 0 or inf; binds only on turns tighter than
        max_lateral_accel / max_yaw_rate^2 [m] of radius (0.25 m by default) and hairpins

    Raises
    ------
    PathError
        for an empty path, one pose, no finite point, or a parameter out of range (named).
    """
    limits = _check_limits(v_d, max_lateral_accel, max_accel, max_yaw_rate, dt)
    v_start = _require('v_start', v_start, 'm/s', '>= 0', lambda x: x >= 0)
    t0 = _require('t0', t0, 's', 'finite', lambda x: True)
    curve, warnings = _prepare(points, limits[0], limits[1], limits[3])
    return _time_curve(curve, 0, limits, v_start, t0, warnings)


def replan(old: TimedPath, new_points, t_now: float, robot_xy=None, *, v_d=None,
           max_lateral_accel=None, max_accel=None, max_yaw_rate=None, dt=None,
           tie_tolerance: float = 0.02) -> TimedPath:
    """A new path taking over from ``old`` at ``t_now`` [s] without a jump in the commanded speed.

    The new curve is entered at its point nearest the anchor: ``robot_xy`` (x, y) [m] if given,
    else the old reference position at t_now; of the local minima of the distance within
    ``tie_tolerance`` [m] of the least, the earliest along the new path, so that a closed or
    self-crossing path is entered at its start, not at its end.  It is timed
    from there at v_start = |v_old(t_now)| with its time axis starting at t_now, so
    ``path_state(pack_path(new), t)`` continues the reference for t >= t_now.  Limits and dt
    default to the old path's.
    """
    given = dict(v_d=v_d, max_lateral_accel=max_lateral_accel, max_accel=max_accel,
                 max_yaw_rate=max_yaw_rate, dt=dt)
    limits = _check_limits(**{k: getattr(old, k) if v is None else v for k, v in given.items()})
    t_now = _require('t_now', t_now, 's', 'finite', lambda x: True)
    ref = path_state(pack_path(old), t_now)
    anchor = np.array(ref[:2]) if robot_xy is None else np.asarray(robot_xy, dtype=np.float64).ravel()
    if anchor.shape != (2,) or not np.all(np.isfinite(anchor)):
        raise PathError(f'replan: robot_xy must be a finite (x, y) [m], got {anchor.tolist()}')
    curve, warnings = _prepare(new_points, limits[0], limits[1], limits[3])
    i0 = min(_entry_index(np.hypot(*(curve.xy - anchor).T), tie_tolerance), curve.s.shape[0] - 2)
    return _time_curve(curve, i0, limits, abs(ref[3]), t_now, warnings)


def _entry_index(dist: np.ndarray, tie_tolerance: float) -> int:
    """The first local minimum of ``dist`` (N,) [m] within ``tie_tolerance`` of the least."""
    local = np.ones(dist.shape[0], dtype=bool)
    local[1:] &= dist[1:] <= dist[:-1]
    local[:-1] &= dist[:-1] <= dist[1:]
    return int(np.flatnonzero(local & (dist <= dist.min() + tie_tolerance))[0])


def pack_path(timed: TimedPath) -> np.ndarray:
    """Flat float64 vector for :func:`path_state`: [dt, m, t0, then m rows (x, y, theta, v, w, dv, dw)]."""
    rows = np.column_stack((timed.x, timed.y, timed.theta, timed.v, timed.w, timed.dv, timed.dw))
    return np.concatenate(([timed.dt, float(rows.shape[0]), timed.t0], rows.ravel()))


@kernel
def path_state_at(pv, off, t):
    """Reference (x_r [m], y_r [m], theta_r [rad], v_r [m/s], w_r [rad/s], dv_r, dw_r) at t [s].

    Linear interpolation between the samples of the packed path that starts at index ``off``
    of ``pv`` (theta along the shorter arc, wrapped after); before t0 the first sample; from
    the last sample on the held final pose with zero twist.  ``off`` lets a packed path sit
    behind another vector's header (:mod:`.trajectories`) without a slice.
    """
    dt, m, t0 = pv[off], int(pv[off + 1]), pv[off + 2]
    f = (t - t0) / dt
    if not f > 0.0:
        f = 0.0
    if f >= m - 1 - _SNAP:
        b = off + HEADER + COLUMNS * (m - 1)
        return pv[b], pv[b + 1], pv[b + 2], 0.0, 0.0, 0.0, 0.0
    k = int(f)
    frac = f - k
    if frac > 1.0 - _SNAP:
        k, frac = k + 1, 0.0
    a = off + HEADER + COLUMNS * k
    if frac < _SNAP:
        return pv[a], pv[a + 1], pv[a + 2], pv[a + 3], pv[a + 4], pv[a + 5], pv[a + 6]
    b = a + COLUMNS
    th = wrap_angle(pv[a + 2] + frac * wrap_angle(pv[b + 2] - pv[a + 2]))
    return (pv[a] + frac * (pv[b] - pv[a]), pv[a + 1] + frac * (pv[b + 1] - pv[a + 1]), th,
            pv[a + 3] + frac * (pv[b + 3] - pv[a + 3]), pv[a + 4] + frac * (pv[b + 4] - pv[a + 4]),
            pv[a + 5] + frac * (pv[b + 5] - pv[a + 5]), pv[a + 6] + frac * (pv[b + 6] - pv[a + 6]))


@kernel
def path_state(pv, t):
    """Reference (x_r [m], y_r [m], theta_r [rad], v_r [m/s], w_r [rad/s], dv_r, dw_r) at t [s].

    :func:`path_state_at` of the packed path ``pv`` (:func:`pack_path`) from its first element.
    A compiled kernel, inlined into numba callers, plain Python too.
    """
    return path_state_at(pv, 0, t)


@kernel
def path_end_time(pv, off):
    """Time [s] of the last sample of the packed path at ``pv[off:]``: the reference holds from then."""
    return pv[off + 2] + (int(pv[off + 1]) - 1) * pv[off]


def path_error(path_xy, robot_xy, chunk: int = 1_000_000) -> np.ndarray:
    """Distance [m] from each robot position (n, 2) to the polyline ``path_xy`` (m, 2): (n,).

    Vectorised over chunks of robot rows so that rows x segments stays near ``chunk`` values
    (about 50 MB for the default, whatever the sizes: 10,000 x 10,000 is 100 chunks).
    A non-finite robot row gives NaN.
    """
    p = np.asarray(path_xy, dtype=np.float64).reshape(-1, 2)
    r = np.asarray(robot_xy, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] == 0:
        raise PathError('path_error: the path has no points')
    if p.shape[0] == 1:
        return np.hypot(r[:, 0] - p[0, 0], r[:, 1] - p[0, 1])
    ax, ay = p[:-1, 0], p[:-1, 1]
    dx, dy = np.diff(p[:, 0]), np.diff(p[:, 1])
    dd = dx * dx + dy * dy
    dd = np.where(dd > 0.0, dd, 1.0)
    out = np.empty(r.shape[0])
    rows = max(1, chunk // ax.shape[0])
    for lo in range(0, r.shape[0], rows):
        rx = r[lo:lo + rows, 0:1] - ax
        ry = r[lo:lo + rows, 1:2] - ay
        f = np.clip((rx * dx + ry * dy) / dd, 0.0, 1.0)
        rx -= f * dx
        ry -= f * dy
        out[lo:lo + rows] = np.sqrt(np.min(rx * rx + ry * ry, axis=1))
    return out

"""The path a follower follows, from the reference's packed plan ``tp`` (no ROS here).

The reference node latches what it follows on ``/reference_plan`` as a packed trajectory
``tp`` (:mod:`..trajectories`); a path follower (:mod:`.rpp`, :mod:`.graceful`, :mod:`.mppi`)
wants the geometric path as poses ``(n, 3)`` (x [m], y [m], yaw [rad]), about one per
``spacing`` [m] of arc length (Nav2's planners: one pose per 0.05 m costmap cell).  The
controller node and the batch simulator both call :func:`plan_path`, so a follower sees the
same path in both.

The plan's time span (:func:`plan_span`):

- a timed path (``scenario.trajectory: path``, a file or a planner's, replanned or not):
  from its first sample t0 (a replan's: the time it took over) to its last, where the
  reference holds its end; its goal is the path's end;
- a built-in curve (circle, line, figure-eight) never ends: its span is [0, ``duration``]
  (``scenario.duration``), so that on a closed curve (the circle) the path holds every lap
  the run can drive, one after another, and the follower does not stop at the end of the
  first lap.  The followers search for their closest pose forward from the last one within
  ``max_robot_pose_search_dist`` of arc length, so overlapping laps do not confuse them.

Sampling: :func:`.trajectories.reference_state` at the path's own samples (a timed path is
linear between them) or, for a curve, at time steps of at most ``spacing / 4`` of arc
length; then resampled evenly in arc length, positions and the unwrapped yaw interpolated
linearly.  Where the reference stands still (a held end) no pose is added.
"""
from __future__ import annotations

import math

import numpy as np

from diffbot_interception.core.paths.timed import path_end_time
from diffbot_interception.core.trajectories import CIRCLE, KIND, PATH, PATH_START, V_D, W_D, reference_state

#: [m] arc length between the follower's poses (Nav2's planners: 0.05 m cells)
PATH_SPACING = 0.05
#: the most poses a plan's path may have (10 km at 0.05 m); beyond, ValueError
MAX_POSES = 200_000
_COARSE = 2001  # samples that estimate a curve's length before the fine sampling


def plan_span(tp, duration: float) -> tuple:
    """(t0 [s], t1 [s]) of the plan ``tp`` that the path covers (module docstring)."""
    tp = np.asarray(tp, dtype=np.float64)
    if int(tp[KIND]) == PATH:
        return float(tp[PATH_START + 2]), float(path_end_time(tp, PATH_START))
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f'scenario.duration must be > 0 [s] to lay out a curve as a path, got {duration!r}')
    return 0.0, float(duration)


def _states(tp, t) -> np.ndarray:
    """(x, y, theta) (k, 3) of the reference at the times ``t`` (k,) [s]."""
    return np.array([reference_state(tp, float(tk))[:3] for tk in t], dtype=np.float64)


def _times(tp, t0: float, t1: float, spacing: float) -> np.ndarray:
    """The times [s] to sample: a timed path's own samples, or a curve's fine grid."""
    if int(tp[KIND]) == PATH:
        dt = float(tp[PATH_START])
        return t0 + dt * np.arange(int(tp[PATH_START + 1]))
    coarse = _states(tp, np.linspace(t0, t1, _COARSE))
    length = float(np.hypot(*np.diff(coarse[:, :2], axis=0).T).sum())
    n = int(math.ceil(4.0 * length / spacing)) + 1
    if n > 4 * MAX_POSES:
        raise ValueError(_too_long(length, spacing))
    return np.linspace(t0, t1, max(n, 2))


def _too_long(length: float, spacing: float) -> str:
    return (f'the plan is {length:.0f} m long: more than {MAX_POSES} poses at {spacing:g} m; '
            f'shorten scenario.duration (a curve is laid out over it)')


def plan_path(tp, duration: float, spacing: float = PATH_SPACING) -> np.ndarray:
    """The follower's path ``(n, 3)`` float64 (x [m], y [m], yaw [rad], C-contiguous) of the
    plan ``tp`` over :func:`plan_span`, one pose per ``spacing`` [m] of arc length (the last
    pose the plan's end); n >= 2 (a plan that does not move gives its start pose twice)."""
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise ValueError(f'spacing must be > 0 [m], got {spacing!r}')
    tp = np.asarray(tp, dtype=np.float64)
    t0, t1 = plan_span(tp, duration)
    states = _states(tp, _times(tp, t0, t1, spacing))
    ds = np.hypot(*np.diff(states[:, :2], axis=0).T)
    keep = np.r_[True, ds > 1e-9]
    states, s = states[keep], np.r_[0.0, np.cumsum(ds[ds > 1e-9])]
    if states.shape[0] < 2:
        return np.ascontiguousarray(np.vstack((states[:1], states[:1])))
    if s[-1] / spacing > MAX_POSES:
        raise ValueError(_too_long(s[-1], spacing))
    k = int(math.ceil(s[-1] / spacing - 1e-9))
    at = np.linspace(0.0, s[-1], k + 1)
    yaw = np.interp(at, s, np.unwrap(states[:, 2]))
    out = np.column_stack((np.interp(at, s, states[:, 0]), np.interp(at, s, states[:, 1]),
                           (yaw + math.pi) % (2.0 * math.pi) - math.pi))
    return np.ascontiguousarray(out)


def same_plan(a, b) -> bool:
    """True if the packed plans ``a`` and ``b`` are the same trajectory (the time-scaled
    reference latches its plan again with only a moved epoch: not a new path)."""
    return a is not None and b is not None and np.array_equal(np.asarray(a), np.asarray(b))


def load_plan_path() -> None:
    """Compile (or load) the reference kernel :func:`plan_path` evaluates, on a small circle."""
    tp = np.zeros(PATH_START)
    tp[KIND], tp[V_D], tp[W_D] = CIRCLE, 1.0, 1.0
    plan_path(tp, 0.2)

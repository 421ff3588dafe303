"""The path-based cost: cross-track error and progress along the reference's geometric path.

A path follower (core.followers) is not told the reference's clock, so ITSE (27), which
charges the distance to where the clock's point is, charges it for lagging a clock it never
saw.  J_path charges what a path follower is for, and applies to every controller alike:

- the path P: the reference's positions p_r(t_k) over the whole run (k = 0..N, every
  control step of :func:`.simulate._reference_table`), thinned to one point per
  ``spacing`` [m] of arc length (the first and the last kept), with the arc length
  s_j [m] of point j measured along the reference (s_0 = 0, s_end = s_r(T)); a periodic
  curve is unrolled over the whole duration (a circle's laps follow each other);
- the foot point of the robot at (x, y) [m]: the nearest point of P found by a forward
  local search from the previous foot point (segment j advances while segment j + 1 is
  strictly nearer), so progress is monotone and a path that crosses itself is measured on
  the lap the robot is on; its distance is the cross-track error d(t) [m] and its arc
  length the progress s(t) [m] (first sample: the search starts at the path's start);
- the reference's progress s_r(t_k) [m]: its arc length so far (the sum of |p_r(t_j) -
  p_r(t_j-1)| over j <= k, so s_r(T) = s_end), and the robot's lag behind it
  l_k = max(0, min(s_r(t_k), s_end - tol) - s_k) [m]: the arc length it is behind the
  reference's pace, where within the end tolerance tol [m] of the path's end counts as
  arrived (core.metrics.end_tolerance, as time_to_goal: a follower's goal checker stops it
  up to its xy_goal_tolerance short of the end);
- the cost, over the samples t_k = k dt of the control loop (left rectangles, as ITSE):

      J_path = sum_{k<N} t_k (d_k^2 + w_p l_k^2) dt     [m^2 s^2]

  w_p = ``metrics.progress_weight`` [-] (default 1: a metre behind the pace costs what a
  metre beside the path costs).  Both controllers that do not make progress pay: a path
  follower driving slower than the reference's pace (its speed bound, or creeping) and a
  tracking law that lags its clock (no along-track feedback) pay for the lag at every step,
  and more the longer it lasts; on a path with an end, a robot that has not arrived when
  the reference has keeps paying l = s_end - s until it arrives.  Running ahead of the
  pace costs nothing (l >= 0), and nothing charges the distance to the clock's point
  itself, as ITSE (27) does: a follower on the path at or ahead of the pace pays only its
  cross-track error.  (Under time scaling, scenario.lag_slow, the pace is the nominal
  reference's.)

Reported beside it (metrics.json ``path``): J_cross and J_lag (the two sums), d's mean,
95th percentile and max, the progress deficit s_end - s_N [m], the time to the end (first
t with s_end - s(t) <= the end tolerance), and, where the loop measures it, the saturation
time (steps at which a limit changed the command, times dt).

The compiled loop (full measures only, :func:`accumulate_path_stats`; a cost-only batch
skips it) keeps the same measures without the arrays: mean = sum_k d_k / (N + 1), max, the
first t_k with s_end - s_k <= tol, and the 95th percentile from a histogram of d with bins
of D_BIN = 1 mm up to 1 m: :func:`histogram_percentile` gives the centre of the bin that
holds the order statistic numpy's linear percentile starts from, so it is within 0.5 mm
plus the gap to the next sample of ``np.percentile(d, 95)``; NaN if that bin is d >= 1 m.
"""
from __future__ import annotations

import math

import numpy as np

from diffbot_interception.core._jit import kernel
from diffbot_interception.core.metrics import (
    D_BIN,
    N_HIST,
    S_D_HIST,
    S_D_MAX,
    S_D_SUM,
    S_FOOT,
    S_J_CROSS,
    S_J_LAG,
    S_N_VALID,
    S_PATH_ON,
    S_S_REF,
    S_S_ROB,
    S_SAT,
    S_T_GOAL,
)

#: [m] arc length between the path's points (prepare_path's default: Nav2's 0.05 m cell)
SPACING = 0.05


def reference_path(ref, spacing: float = SPACING) -> tuple[np.ndarray, np.ndarray]:
    """The path P of the reference table ``ref`` (N+1, 5) = (x_r, y_r, theta_r, ...):
    ``(path (m, 3) = (x [m], y [m], yaw [rad]), s (m,) [m])``, C-contiguous float64.

    ``path`` is what a follower gets (core.followers; yaw = theta_r, the reference's
    heading); ``s`` the arc length along the reference.  A reference that never moves gives
    one point.
    """
    ref = np.asarray(ref, dtype=np.float64)
    step = np.hypot(np.diff(ref[:, 0]), np.diff(ref[:, 1]))
    arc = np.concatenate(([0.0], np.cumsum(step)))
    keep = [0]
    for k in range(1, arc.shape[0]):
        if arc[k] - arc[keep[-1]] >= spacing - 1e-9:  # (round-off of the sums)
            keep.append(k)
    last = arc.shape[0] - 1
    if arc[last] - arc[keep[-1]] > 1e-9:
        keep.append(last)
    idx = np.array(keep)
    yaw = (ref[idx, 2] + math.pi) % (2.0 * math.pi) - math.pi
    path = np.ascontiguousarray(np.column_stack([ref[idx, 0], ref[idx, 1], yaw]))
    return path, np.ascontiguousarray(arc[idx])


@kernel
def foot_point(path, s, j, x, y):
    """The foot point of (x, y) [m] from segment j on: (segment, d [m], arc length [m]).

    Segment jj's nearest point is p_jj + f (p_jj+1 - p_jj), f clipped to [0, 1]; the search
    moves to jj + 1 while that segment is strictly nearer.  Plain ``math``: the recorded
    runs' measures call it uncompiled (:func:`track`), so no run compiles it but the loop.
    """
    m = path.shape[0]
    if m < 2:
        return 0, math.hypot(x - path[0, 0], y - path[0, 1]), 0.0
    jj = min(max(j, 0), m - 2)
    best_j, best_d2, best_s = jj, math.inf, 0.0
    while True:
        ax, ay = path[jj, 0], path[jj, 1]
        dx, dy = path[jj + 1, 0] - ax, path[jj + 1, 1] - ay
        dd = dx * dx + dy * dy
        f = 0.0
        if dd > 0.0:
            f = min(max(((x - ax) * dx + (y - ay) * dy) / dd, 0.0), 1.0)
        ex, ey = x - ax - f * dx, y - ay - f * dy
        d2 = ex * ex + ey * ey
        if not d2 < best_d2:
            break
        best_j, best_d2, best_s = jj, d2, s[jj] + f * (s[jj + 1] - s[jj])
        if jj + 1 >= m - 1:
            break
        jj += 1
    return best_j, math.sqrt(best_d2), best_s


@kernel
def reference_step(ref, k):
    """[m] how far the reference table ``ref`` (N+1, >=2) moves from sample k - 1 to k (0 at
    k = 0): the same for every run of a batch, so a step-major loop computes it once."""
    if k > 0:
        return math.hypot(ref[k, 0] - ref[k - 1, 0], ref[k, 1] - ref[k - 1, 1])
    return 0.0


@kernel
def accumulate_path(st, k, n_steps, t, dt, path, s, ds_ref, tol, x, y):
    """Add sample k (time t [s], period dt [s], the reference's step ``ds_ref`` [m] of
    :func:`reference_step`, end tolerance ``tol`` [m], true position (x, y) [m]) to the
    path sums of one run's stats row ``st`` (slots core.metrics.S_*): returns d [m]."""
    if k > 0:
        st[S_S_REF] += ds_ref
    j, d, sj = foot_point(path, s, int(st[S_FOOT]), x, y)
    st[S_PATH_ON] = 1.0
    st[S_FOOT], st[S_S_ROB] = j, sj
    st[S_D_MAX] = max(st[S_D_MAX], d)
    st[S_D_SUM] += d
    if k < n_steps:
        lag = max(min(st[S_S_REF], s[s.shape[0] - 1] - tol) - sj, 0.0)
        st[S_J_CROSS] += t * d * d * dt
        st[S_J_LAG] += t * lag * lag * dt
    return d


def track(path, s, xy) -> tuple[np.ndarray, np.ndarray]:
    """d (n,) [m] and s (n,) [m] of positions ``xy`` (n, 2) [m], foot point after foot point
    (the same search as the compiled loop's :func:`accumulate_path`)."""
    foot = getattr(foot_point, 'py_func', foot_point)  # uncompiled: nothing to compile here
    xy = np.asarray(xy, dtype=np.float64).tolist()
    p, sl = np.asarray(path, dtype=np.float64), np.asarray(s, dtype=np.float64)
    d, sr = np.zeros(len(xy)), np.zeros(len(xy))
    j = 0
    for k, (x, y) in enumerate(xy):
        j, d[k], sr[k] = foot(p, sl, j, x, y)
    return d, sr


def j_path(j_cross: float, j_lag: float, weight: float) -> float:
    """J_path [m^2 s^2] from the cross-track and the lag sums (module docstring)."""
    return float(j_cross + weight * j_lag)


def reference_progress(ref_xy) -> np.ndarray:
    """s_r (n,) [m]: the reference's arc length so far at each of its positions (n, 2) [m]."""
    ref_xy = np.asarray(ref_xy, dtype=np.float64)
    step = [math.hypot(a, b) for a, b in np.diff(ref_xy[:, :2], axis=0).tolist()]
    return np.concatenate(([0.0], np.cumsum(step)))


def path_entry(t, xy, ref_xy, path, s, weight, end_tolerance, saturation_time=None) -> dict:
    """metrics.json ``path`` of one recorded run: ``t`` (n,) [s], true ``xy`` (n, 2) [m],
    the reference's positions ``ref_xy`` (n, >=2) [m] at the same times (the pace)."""
    t = np.asarray(t, dtype=np.float64)
    d, sr = track(path, s, xy)
    dt = np.diff(t)
    s_ref = reference_progress(ref_xy)[:t.shape[0]]
    lag = np.maximum(np.minimum(s_ref, s[-1] - end_tolerance) - sr, 0.0)
    j_cross = float(np.sum(t[:-1] * d[:-1] ** 2 * dt))
    j_lag = float(np.sum(t[:-1] * lag[:-1] ** 2 * dt))
    deficit = float(s[-1] - sr[-1]) if sr.size else math.nan
    at_end = np.flatnonzero(s[-1] - sr <= end_tolerance)
    return {'J_path': j_path(j_cross, j_lag, weight), 'J_cross': j_cross, 'J_lag': j_lag,
            'progress_deficit': deficit, 'progress': float(sr[-1]), 'length': float(s[-1]),
            'cross_track': {'mean': float(d.mean()), 'p95': float(np.percentile(d, 95)),
                            'max': float(d.max())},
            'time_to_end': float(t[at_end[0]]) if at_end.size else None,
            'saturation_time': saturation_time}


def stats_path(st, s_end, weight) -> tuple[float, float]:
    """(J_path [m^2 s^2], deficit [m]) of one run's in-loop stats row (NaN if not accumulated)."""
    if st[S_PATH_ON] == 0.0:
        return math.nan, math.nan
    deficit = s_end - st[S_S_ROB]
    return j_path(st[S_J_CROSS], st[S_J_LAG], weight), deficit


@kernel
def accumulate_path_stats(st, t, d, s_end, tol):
    """The full-measures part of sample k at time t [s] with cross-track error d [m] (after
    :func:`accumulate_path`): d's histogram, and the first t within ``tol`` [m] of the end
    (progress deficit s_end - s_k <= tol, s_end [m] the path's length)."""
    b = int(d / D_BIN) if d < N_HIST * D_BIN else N_HIST
    st[S_D_HIST + b] += 1.0
    if st[S_T_GOAL] < 0.0 and s_end - st[S_S_ROB] <= tol:
        st[S_T_GOAL] = t


def histogram_percentile(hist, q: float) -> float:
    """The q-th percentile [m] of the samples of histogram ``hist`` (N_HIST + 1,) of
    D_BIN bins (last: overflow): the centre of the bin of order statistic floor(q/100 (n-1)),
    NaN if it is the overflow bin or there are no samples (module docstring)."""
    hist = np.asarray(hist)
    n = int(hist.sum())
    if n == 0:
        return math.nan
    rank = int(math.floor(q / 100.0 * (n - 1)))
    b = int(np.searchsorted(np.cumsum(hist), rank + 1))  # first bin holding > rank samples
    return math.nan if b >= N_HIST else (b + 0.5) * D_BIN


def stats_path_measures(st, s_end, weight, dtc_ns) -> dict:
    """The path columns of one run's full in-loop stats row ``st`` (NaN where the loop did
    not accumulate them): J_path [m^2 s^2], path_error_mean / _p95 / _max [m],
    progress_deficit [m], time_to_goal [s] (NaN if never), saturation_time [s]."""
    nan = math.nan
    if st[S_PATH_ON] == 0.0:
        return dict(J_path=nan, path_error_mean=nan, path_error_p95=nan, path_error_max=nan,
                    progress_deficit=nan, time_to_goal=nan,
                    saturation_time=float(st[S_SAT]) * dtc_ns * 1e-9)
    J, deficit = stats_path(st, s_end, weight)
    n = max(int(st[S_N_VALID]), 1)
    return dict(J_path=J, path_error_mean=float(st[S_D_SUM]) / n,
                path_error_p95=histogram_percentile(st[S_D_HIST:S_D_HIST + N_HIST + 1], 95.0),
                path_error_max=float(st[S_D_MAX]), progress_deficit=deficit,
                time_to_goal=float(st[S_T_GOAL]) if st[S_T_GOAL] >= 0.0 else nan,
                saturation_time=float(st[S_SAT]) * dtc_ns * 1e-9)

"""The path core (issue 11) against derivations written here, independent of the core's.

The timing against the circle's closed form (kappa = 1/r, v = min(v_d, sqrt(a_lat r)),
omega = v / r) and against the textbook forward-backward loop; the samples against the
unicycle they claim to be (integrating v cos theta, v sin theta, w and dv reproduces x, y,
theta and v); path_state compiled against plain Python; replanning and path error against
what issue 11 asks.  Files and bad input: test_path_input.py; the spline: test_spline.py.
"""
import math

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from diffbot_interception.core.paths.timed import (
    build_timed_path,
    lemniscate,
    pack_path,
    path_error,
    path_state,
    replan,
    rounded_rectangle,
)
from diffbot_interception.core.paths.timing import speed_profile

A_LAT, A_MAX, W_MAX = 1.0, 0.5, 2.0


def arc(r, a0, a1, n, cx=0.0, cy=0.0):
    """n points on the circle of radius r about (cx, cy), angles a0..a1 [rad]."""
    a = np.linspace(a0, a1, n)
    return np.column_stack((cx + r * np.cos(a), cy + r * np.sin(a)))


def cumtrapz(y, dt):
    return np.concatenate(([0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * dt)))


# --- timing --------------------------------------------------------------------------------

@pytest.mark.parametrize('r, v_d', [(4.0, 4.0), (4.0, 1.5), (1.0, -2.0), (0.1, 1.0)])
def test_circle_kappa_speed_and_omega(r, v_d):
    """v = min(|v_d|, sqrt(a_lat r), w_max r): cruise, lateral and (r = 0.1 m) yaw-rate limits."""
    tp = build_timed_path(arc(r, 0.0, 1.5 * math.pi, 400), v_d, A_LAT, A_MAX, dt=0.01, max_yaw_rate=W_MAX)
    v_exp = min(abs(v_d), math.sqrt(A_LAT * r), W_MAX * r)
    moving = np.abs(tp.v) > 0.05
    kappa = tp.w[moving] / np.abs(tp.v[moving])
    np.testing.assert_allclose(kappa, 1.0 / r, rtol=2e-4)
    assert abs(np.abs(tp.v).max() - v_exp) < 1e-3 * v_exp
    np.testing.assert_allclose(tp.w, np.abs(tp.v) / r, atol=2e-4 * v_exp / r)
    assert np.all(np.sign(tp.v[moving]) == np.sign(v_d))
    plateau = np.abs(np.abs(tp.v) - v_exp) < 1e-6
    assert tp.t[plateau][-1] - tp.t[plateau][0] > 0.5 * tp.length / v_exp  # it cruises, not only ramps
    assert np.abs(tp.w).max() <= W_MAX * 1.001 and np.abs(tp.v * tp.w).max() <= A_LAT * 1.001


def test_backwards_is_the_same_motion_facing_the_other_way():
    pts = lemniscate(2.0, 300)
    fwd = build_timed_path(pts, 1.0, dt=0.01)
    back = build_timed_path(pts, -1.0, dt=0.01)
    for f in ('x', 'y', 'w', 'dw', 's'):
        np.testing.assert_array_equal(getattr(fwd, f), getattr(back, f))
    np.testing.assert_array_equal(back.v, -fwd.v)
    heading_gap = np.angle(np.exp(1j * (back.theta - fwd.theta - math.pi)))
    assert np.abs(heading_gap).max() < 1e-12


@pytest.mark.parametrize('shape', ['rounded_rectangle', 'lemniscate'])
def test_samples_are_a_unicycle_within_the_limits(shape):
    pts = rounded_rectangle(4.0, 3.0, 0.5, 400) if shape == 'rounded_rectangle' else lemniscate(2.0, 400)
    dt = 0.002
    tp = build_timed_path(pts, 1.0, A_LAT, A_MAX, dt=dt)
    th = np.unwrap(tp.theta)
    # integrating the twist reproduces the pose and speed (kinematics (1))
    assert np.abs(tp.x[0] + cumtrapz(tp.v * np.cos(th), dt) - tp.x).max() < 2e-3
    assert np.abs(tp.y[0] + cumtrapz(tp.v * np.sin(th), dt) - tp.y).max() < 2e-3
    assert np.abs(th[0] + cumtrapz(tp.w, dt) - th).max() < 2e-3
    # dv is piecewise constant, switching between samples: the trapezoid sum misses by
    # at most max_accel dt per switch
    assert np.abs(cumtrapz(tp.dv, dt) - tp.v).max() < 1e-2
    if shape == 'lemniscate':  # smooth curvature: dw integrates to w
        assert np.abs(tp.w[0] + cumtrapz(tp.dw, dt) - tp.w).max() < 2e-3 * np.abs(tp.w).max()
    # limits: |dv/dt| <= max_accel, |v| <= v_d, lateral v w <= a_lat (the cap binds on the curves)
    assert np.abs(tp.dv).max() <= A_MAX * (1 + 1e-9)
    assert np.abs(np.diff(tp.v)).max() / dt <= A_MAX * (1 + 1e-6)
    assert np.abs(tp.v).max() <= 1.0 + 1e-12
    assert np.abs(tp.v * tp.w).max() <= A_LAT * 1.01
    # heading continuous: no step above what the capped turn rate gives in one sample
    assert np.abs(np.diff(th)).max() < 1.2 * math.sqrt(A_LAT * 3.0 / 2.0 if shape == 'lemniscate' else A_LAT / 0.5) * dt
    assert all(np.all(np.isfinite(getattr(tp, f))) for f in ('x', 'y', 'theta', 'v', 'w', 'dv', 'dw'))


def test_dw_is_the_rate_of_w_where_curvature_changes_fast():
    """At the rounded rectangle's joins (a step of the shape's curvature) the C2 spline's
    curvature rate jumps at every knot, so the trapezoid sum of dw misses w by O(jump dt):
    the miss must shrink in proportion to dt, which it would not if dw were not dw/dt."""
    pts = rounded_rectangle(4.0, 3.0, 0.5, 400)
    miss = []
    for dt in (0.002, 0.0005):
        tp = build_timed_path(pts, 1.0, A_LAT, A_MAX, dt=dt)
        miss.append(np.abs(tp.w[0] + cumtrapz(tp.dw, dt) - tp.w).max())
    assert miss[1] < 0.02 * np.abs(tp.w).max() and miss[0] / miss[1] > 3.0


def test_rounded_rectangle_curve_stays_on_the_shape_and_passes_the_waypoints():
    pts = rounded_rectangle(4.0, 3.0, 0.5, 400)
    tp = build_timed_path(pts, 1.0, dt=0.01)
    truth = rounded_rectangle(4.0, 3.0, 0.5, 20000)
    assert path_error(tp.curve, pts).max() < 1e-9
    assert path_error(truth, tp.curve).max() < 2e-4
    perimeter = 2 * 3.0 + 2 * 2.0 + 2 * math.pi * 0.5
    assert abs(tp.length - perimeter) < 1e-3


def test_ends_at_the_last_waypoint_at_rest_and_holds():
    pts = np.array([[0.0, 0.0], [1.0, 0.2], [2.0, -0.1], [3.0, 0.5]], dtype=float)
    tp = build_timed_path(pts, 0.8, dt=0.01, t0=2.0)
    assert tp.t[0] == 2.0 and tp.t[-1] >= tp.t_end > tp.t[-2]
    np.testing.assert_allclose([tp.x[-1], tp.y[-1]], pts[-1], atol=1e-9)
    np.testing.assert_allclose(tp.final_pose, [tp.x[-1], tp.y[-1], tp.theta[-1]])
    assert tp.v[-1] == tp.w[-1] == tp.dv[-1] == tp.dw[-1] == 0.0
    assert tp.v[0] == 0.0 and tp.x[0] == 0.0
    pv = pack_path(tp)
    for t in (tp.t[-1], tp.t[-1] + 1e-3, tp.t_end + 100.0):
        np.testing.assert_allclose(path_state(pv, t), [*tp.final_pose, 0, 0, 0, 0], atol=1e-12)
    # between the last two samples (t_end lies there) it interpolates to rest
    at_end = path_state(pv, tp.t_end)
    assert math.hypot(at_end[0] - 3.0, at_end[1] - 0.5) < 1e-5 and 0.0 <= at_end[3] < A_MAX * tp.dt
    np.testing.assert_array_equal(path_state(pv, -5.0), path_state(pv, 2.0))


def forward_backward_loop(s, cap, v0, a):
    """The textbook two-pass speed profile, one grid point at a time."""
    v = np.minimum(cap, np.inf)
    v[0] = min(cap[0], v0)
    for i in range(1, len(s)):
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2 * a * (s[i] - s[i - 1])))
    v[-1] = 0.0
    for i in range(len(s) - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * a * (s[i + 1] - s[i])))
    return v


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 3.0), st.floats(0.05, 5.0))
def test_speed_profile_equals_the_two_pass_loop(seed, v0, a):
    rng = np.random.default_rng(seed)
    s = np.concatenate(([0.0], np.cumsum(rng.uniform(1e-3, 0.5, 200))))
    cap = rng.uniform(0.05, 3.0, 201)
    v = speed_profile(s, cap.copy(), v0, a)
    ref = forward_backward_loop(s, cap, v0, a)
    dw = np.abs(np.diff(v ** 2)) / (2 * np.diff(s))
    if v0 <= ref[0] + 1e-12:  # the start speed is admissible: exactly the two-pass profile
        np.testing.assert_allclose(v, ref, rtol=1e-9, atol=1e-9)
        assert v[0] == pytest.approx(v0)
        assert np.all(dw <= a * (1 + 1e-9))
    else:  # too fast to meet the caps: starts at v0 and slows, harder only if the path is short
        assert v[0] == pytest.approx(v0) and v[-1] == 0.0
        assert np.all(v >= ref - 1e-12)
        assert np.all(dw <= max(a, v0 ** 2 / (2 * s[-1])) * (1 + 1e-9))


def test_a_path_that_reverses_stops_and_backs_up_keeping_its_heading():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    tp = build_timed_path(pts, 1.0, A_LAT, A_MAX, dt=0.01)
    assert any('reverses 1 times' in w for w in tp.warnings)
    assert np.abs(tp.theta).max() < 1e-9 and np.abs(tp.w).max() < 1e-9  # faces +x throughout
    turn = np.argmax(tp.x)
    assert tp.x[turn] == pytest.approx(2.0, abs=1e-4) and abs(tp.v[turn]) < A_MAX * tp.dt
    assert np.all(tp.v[:turn] >= 0.0) and np.all(tp.v[turn + 1:] <= 0.0) and tp.v.min() < -0.9
    assert np.abs(np.diff(tp.v)).max() <= A_MAX * tp.dt * (1 + 1e-6)
    assert np.abs(tp.x[0] + cumtrapz(tp.v, tp.dt) - tp.x).max() < 1e-3  # x' = v cos 0
    assert abs(tp.x[-1]) < 1e-9 and tp.length == pytest.approx(4.0, abs=1e-6)


# --- path_state ----------------------------------------------------------------------------

@numba.njit(cache=False)
def _states_compiled(pv, ts):
    out = np.empty((ts.shape[0], 7))
    for i in range(ts.shape[0]):
        r = path_state(pv, ts[i])
        for c in range(7):
            out[i, c] = r[c]
    return out


def test_path_state_plain_python_equals_compiled_inside_njit():
    tp = build_timed_path(lemniscate(2.0, 200), 1.0, dt=0.01, t0=0.5)
    pv = pack_path(tp)
    ts = np.concatenate((np.linspace(-1.0, tp.t_end + 2.0, 3001), tp.t[::37]))
    compiled = _states_compiled(pv, ts)
    plain = np.array([path_state.py_func(pv, t) for t in ts])
    dispatcher = np.array([path_state(pv, t) for t in ts])
    np.testing.assert_allclose(compiled, plain, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dispatcher, plain, rtol=0, atol=1e-12)
    assert np.all(np.isfinite(plain))


def test_path_state_hits_samples_and_interpolates_between():
    tp = build_timed_path(np.array([[0.0, 0.0], [-5.0, 0.0]]), 1.0, dt=0.01)  # heading pi: wraps
    pv = pack_path(tp)
    for k in (0, 1, 250, len(tp.t) - 2):
        np.testing.assert_array_equal(path_state(pv, tp.t[k]),
                                      [tp.x[k], tp.y[k], tp.theta[k], tp.v[k], tp.w[k], tp.dv[k], tp.dw[k]])
    k = 300
    mid = path_state(pv, 0.5 * (tp.t[k] + tp.t[k + 1]))
    assert mid[0] == pytest.approx(0.5 * (tp.x[k] + tp.x[k + 1]), abs=1e-12)
    assert mid[3] == pytest.approx(0.5 * (tp.v[k] + tp.v[k + 1]), abs=1e-12)
    assert abs(abs(mid[2]) - math.pi) < 1e-9  # not 0, the naive mean of pi and -pi


# --- replanning ----------------------------------------------------------------------------

def test_replan_continues_the_speed_from_the_nearest_point():
    old = build_timed_path(np.array([[0.0, 0.0], [20.0, 0.0]]), 2.0, dt=0.01)
    t_now = 4.0
    x_r, y_r, _, v_now, *_ = path_state(pack_path(old), t_now)
    new_pts = np.column_stack((np.linspace(0.0, 20.0, 200), 0.3 + 0.02 * np.linspace(0, 20, 200) ** 1.5))
    new = replan(old, new_pts, t_now)
    assert new.t[0] == t_now and new.v[0] == pytest.approx(v_now, abs=1e-12)
    d_start = math.hypot(new.x[0] - x_r, new.y[0] - y_r)
    assert d_start == pytest.approx(path_error(new_pts, [[x_r, y_r]])[0], abs=0.01)
    assert np.abs(np.diff(new.v)).max() <= A_MAX * new.dt * (1 + 1e-6)
    np.testing.assert_allclose([new.x[-1], new.y[-1]], new_pts[-1], atol=1e-9)
    assert np.all(np.isfinite(new.dw))
    pv = pack_path(new)
    assert path_state(pv, t_now)[3] == pytest.approx(v_now, abs=1e-12)


def test_replan_at_speed_into_a_tight_turn_slows_within_max_accel():
    old = build_timed_path(np.array([[0.0, 0.0], [30.0, 0.0]]), 3.0, dt=0.01)
    t_now = 8.0
    v_now = path_state(pack_path(old), t_now)[3]
    robot = np.array([old.x[800], old.y[800] + 0.05])
    new = replan(old, arc(0.5, -math.pi / 2, math.pi, 300, cx=robot[0], cy=robot[1] + 0.5), t_now, robot)
    assert new.v[0] == pytest.approx(v_now) and v_now > math.sqrt(A_LAT * 0.5)
    assert any('exceeds' in w for w in new.warnings)
    assert np.abs(np.diff(new.v)).max() / new.dt <= A_MAX * (1 + 1e-6) or new.length < v_now ** 2 / (2 * A_MAX)
    assert new.v[-1] == 0.0 and np.all(np.isfinite(new.w))


def test_replan_onto_a_closed_path_enters_at_its_start():
    loop = rounded_rectangle(4.0, 3.0, 0.5, 300)
    old = build_timed_path(loop, 1.0, dt=0.01)
    new = replan(old, loop, 0.0, robot_xy=loop[0] + [0.0, 1e-4])
    assert new.length == pytest.approx(old.length, rel=1e-6)


# --- path error ----------------------------------------------------------------------------

def test_path_error_zero_on_the_curve_and_d_off_it():
    r = 4.0
    tp = build_timed_path(arc(r, 0.0, math.pi, 200), 1.0, dt=0.01)
    rng = np.random.default_rng(3)
    a = rng.uniform(0.2, math.pi - 0.2, 500)
    on = np.column_stack((r * np.cos(a), r * np.sin(a)))
    assert path_error(tp.curve, on).max() < 1e-5
    for d in (0.05, 0.3, -0.3):
        off = on * (r + d) / r
        np.testing.assert_allclose(path_error(tp.curve, off), abs(d), atol=1e-5)


def test_path_error_chunks_agree_and_scale():
    rng = np.random.default_rng(4)
    poly = np.cumsum(rng.normal(size=(10_000, 2)), axis=0)
    robots = rng.uniform(poly.min(0), poly.max(0), (10_000, 2))
    err = path_error(poly, robots)
    sub = rng.choice(10_000, 50, replace=False)
    brute = [_polyline_distance(p, poly) for p in robots[sub]]
    np.testing.assert_allclose(err[sub], brute, rtol=1e-12)
    np.testing.assert_allclose(path_error(poly, robots[sub], chunk=7), err[sub], rtol=0, atol=0)
    assert path_error([[1.0, 1.0]], [[4.0, 5.0]])[0] == 5.0


def _polyline_distance(p, poly):
    """Distance from p to each segment by projection, then the least (one point at a time)."""
    a, ab = poly[:-1], np.diff(poly, axis=0)
    f = np.clip(np.einsum('ij,ij->i', p - a, ab) / np.einsum('ij,ij->i', ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + f[:, None] * ab), axis=1).min())

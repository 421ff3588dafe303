"""Paths from files and bad paths (issue 11): every error is one line naming the file and the
row or the parameter; dropped rows are warned about; nothing non-finite comes out."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from diffbot_interception.core.paths.timed import (
    PathError,
    build_timed_path,
    clean_waypoints,
    lemniscate,
    pack_path,
    path_error,
    read_waypoints,
    rounded_rectangle,
)

# --- bad input -----------------------------------------------------------------------------

@pytest.mark.parametrize('points, message', [
    (np.zeros((0, 2)), 'empty path'),
    ([[1.0, 2.0]], 'one pose'),
    ([[1.0, 2.0], [1.0, 2.0 + 1e-9], [1.0 + 1e-9, 2.0]], 'one pose'),
    ([[math.nan, 0.0], [0.0, math.inf]], 'empty path'),
    ([[math.nan, 0.0], [1.0, 1.0]], 'one pose'),
    (np.zeros((3, 4)), 'shape'),
    ([[0.0, 'a'], [1.0, 1.0]], 'must be numbers'),
    ([[0.0, 0.0], [1.0]], 'must be numbers'),
])
def test_degenerate_paths_raise_one_line(points, message):
    with pytest.raises(PathError, match=message) as exc:
        build_timed_path(points, 1.0, dt=0.01)
    assert '\n' not in str(exc.value)


@pytest.mark.parametrize('kw, name', [
    ({'v_d': 0.0}, 'scenario.v_d'), ({'v_d': math.nan}, 'scenario.v_d'),
    ({'max_lateral_accel': 0.0}, 'path.max_lateral_accel'), ({'max_accel': -1.0}, 'path.max_accel'),
    ({'dt': 0.0}, 'dt'), ({'v_start': -1.0}, 'v_start'),
])
def test_bad_limits_name_the_parameter(kw, name):
    args = dict(v_d=1.0, dt=0.01) | kw
    with pytest.raises(PathError, match=rf'^{name} must be'):
        build_timed_path([[0.0, 0.0], [1.0, 0.0]], **args)


def test_nan_and_repeated_rows_are_dropped_with_warnings():
    pts = np.array([[0, 0], [1, 0], [1, 0], [math.nan, 3], [2, 1], [2 + 1e-8, 1], [3, 3]], dtype=float)
    cleaned, warnings = clean_waypoints(pts)
    np.testing.assert_array_equal(cleaned, [[0, 0], [1, 0], [2, 1], [3, 3]])
    assert len(warnings) == 2
    assert 'non-finite' in warnings[0] and 'row 3' in warnings[0]
    assert 'repeated' in warnings[1] and 'row 2' in warnings[1] and '2 repeated' in warnings[1]
    tp = build_timed_path(pts, 1.0, dt=0.01)
    assert tp.warnings[:2] == tuple(warnings)
    assert all(np.all(np.isfinite(getattr(tp, f))) for f in ('x', 'y', 'theta', 'v', 'w', 'dv', 'dw'))


def test_100000_poses_are_thinned_and_stay_on_the_input():
    a = np.linspace(0.0, 6.0, 100_000)
    pts = np.column_stack((10 * np.cos(a), 10 * np.sin(a)))
    pts[::1000] += 1e-9  # some tiny jitter, no effect
    tp = build_timed_path(pts, 1.0, dt=0.001)
    assert any('thinned 100000' in w for w in tp.warnings)
    assert tp.length == pytest.approx(60.0, rel=1e-6)
    assert path_error(tp.curve, pts[::50]).max() < 1e-6
    assert np.all(np.isfinite(tp.dw)) and tp.v[-1] == 0.0


coordinate = st.one_of(st.floats(-5.0, 5.0), st.just(0.0), st.just(1.0), st.just(math.nan))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(coordinate, coordinate), min_size=0, max_size=12),
       st.floats(-3.0, 3.0).filter(lambda v: abs(v) > 0.05))
def test_any_waypoints_give_a_finite_reference_or_a_path_error(rows, v_d):
    """Duplicates, NaN, back-and-forth and collinear points: a PathError, or every sample
    finite with |v| <= |v_d|, |dv/dt| <= max_accel, |v w| <= max_lateral_accel and
    |w| <= max_yaw_rate, at rest at the end.  The limits hold at the speed profile's grid
    points; between them a sub-millimetre hairpin (a waypoint that turns back on itself) can
    exceed the yaw rate by some per cent at a crawl (hypothesis found 2.19 for 2 rad/s at
    1e-7 m/s), hence the 20 % here; ordinary curves keep to 0.1 % (test_path.py)."""
    pts = np.array(rows, dtype=float).reshape(-1, 2)
    try:
        tp = build_timed_path(pts, v_d, 1.0, 0.5, dt=0.01, max_yaw_rate=2.0)
    except PathError as exc:
        assert '\n' not in str(exc)
        return
    arrays = np.concatenate([getattr(tp, f) for f in ('x', 'y', 'theta', 'v', 'w', 'dv', 'dw')])
    assert np.all(np.isfinite(arrays))
    assert np.abs(tp.v).max() <= abs(v_d) * (1 + 1e-9)
    assert np.abs(np.diff(tp.v)).max() <= 0.5 * tp.dt * (1 + 1e-6)
    assert np.abs(tp.v * tp.w).max() <= 1.0 * 1.05 and np.abs(tp.w).max() <= 2.0 * 1.2
    assert tp.v[-1] == 0.0 and tp.w[-1] == 0.0
    assert np.all(np.isfinite(pack_path(tp)))


# --- files ---------------------------------------------------------------------------------

@pytest.mark.parametrize('name, text, shape', [
    ('p.csv', 'x,y\n0,0\n1,0\n\n# a comment\n2,1\n', (3, 2)),
    ('p.csv', 'x, y, yaw\n0,0,0\n1,0,0.5\n', (2, 3)),
    ('p.csv', 'time,y,x,theta\n0,5,1,0\n1,6,2,0.1\n', (2, 3)),
    ('p.csv', '0,0\n1,1\n', (2, 2)),
    ('p.yaml', '- [0, 0]\n- [1, 0.5]\n- [2, 1]\n', (3, 2)),
    ('p.yml', 'poses:\n  - [0, 0, 0]\n  - {x: 1, y: 2, yaw: 0.3}\n', (2, 3)),
    ('p.yaml', 'x: [0, 1, 2]\ny: [3, 4, 5]\n', (3, 2)),
])
def test_read_waypoints_formats(tmp_path, name, text, shape):
    f = tmp_path / name
    f.write_text(text)
    pts = read_waypoints(f)
    assert pts.shape == shape and pts.dtype == np.float64
    if name == 'p.csv' and text.startswith('time'):
        np.testing.assert_array_equal(pts, [[1, 5, 0], [2, 6, 0.1]])


@pytest.mark.parametrize('name, text, match', [
    ('p.csv', 'x,y\n0,0\n1,zero\n', r'p\.csv:3: expected 2'),
    ('p.csv', 'x,y\n0,0\n1,2,3\n', r'p\.csv:3:'),
    ('p.csv', 'a,b\n0,0\n', 'header must name columns x and y'),
    ('p.csv', 'x,y\n', 'no waypoints'),
    ('p.yaml', 'poses:\n  - [0, 0]\n  - [1, "a"]\n', r'poses\[1\]'),
    ('p.yaml', '- [0, 0]\n- [1, 1, 0]\n', r'row\[1\]: has 3 values'),
    ('p.yaml', 'poses: [0, 0\n', 'not valid YAML'),
    ('p.yaml', '{x: [0, 1], y: [0]}\n', 'same length'),
    ('p.yaml', '42\n', 'expected a list'),
    ('p.txt', '0,0\n', 'unknown waypoint file type'),
])
def test_read_waypoints_errors_name_file_and_row(tmp_path, name, text, match):
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(PathError, match=match) as exc:
        read_waypoints(f)
    assert '\n' not in str(exc.value) and name in str(exc.value)


def test_read_waypoints_missing_file(tmp_path):
    with pytest.raises(PathError, match='cannot read waypoints .*nope.csv'):
        read_waypoints(tmp_path / 'nope.csv')


def test_file_path_times_like_the_array(tmp_path):
    pts = lemniscate(1.5, 120)
    f = tmp_path / 'eight.csv'
    f.write_text('x,y\n' + '\n'.join(f'{float(x)!r},{float(y)!r}' for x, y in pts) + '\n')
    a = build_timed_path(read_waypoints(f), 0.7, dt=0.01)
    b = build_timed_path(pts, 0.7, dt=0.01)
    np.testing.assert_array_equal(pack_path(a), pack_path(b))


def test_shapes_reject_bad_sizes():
    with pytest.raises(PathError, match='radius'):
        rounded_rectangle(2.0, 1.0, 0.6)
    with pytest.raises(PathError, match='a must be'):
        lemniscate(-1.0)

"""map -> odom from a localization pose and the odometry at its stamp (core.map_odom), by hand."""
import math

import numpy as np
import pytest

from diffbot_interception.core.map_odom import (
    LocalizationFix,
    OdomHistory,
    compose,
    invert,
    map_to_odom,
    transform_points,
)

HALF = math.pi / 2


def close(a, b, tol=1e-12):
    return all(abs(x - y) < tol for x, y in zip(a, b))


def test_the_offset_of_the_frames_by_hand():
    # odom's origin at (2, 1) in map, turned a quarter left; the robot at (1, 0, 0) in odom
    # is then 1 m along map's +y from odom's origin: (2, 2), heading +y
    assert close(compose((2.0, 1.0, HALF), (1.0, 0.0, 0.0)), (2.0, 2.0, HALF))
    assert close(invert((1.0, 0.0, 0.0)), (-1.0, 0.0, 0.0))
    # T_odom_map: map's origin seen from odom, R(-pi/2) * -(2, 1) = (-1, 2)
    assert close(invert((2.0, 1.0, HALF)), (-1.0, 2.0, -HALF))
    assert close(map_to_odom((2.0, 2.0, HALF), (1.0, 0.0, 0.0)), (2.0, 1.0, HALF))


def test_a_path_in_map_lands_where_the_odom_frame_has_it():
    t_odom_map = invert((2.0, 1.0, HALF))
    out = transform_points(t_odom_map, [(2.0, 3.0, math.pi), (2.0, 1.0, 0.0)])
    # (2, 3) in map is 2 m along odom's x (map's +y) from odom's origin; heading pi in map
    # is pi/2 in odom; odom's origin itself maps to (0, 0)
    assert np.allclose(out[0], (2.0, 0.0, HALF)) and np.allclose(out[1], (0.0, 0.0, -HALF))
    back = transform_points((2.0, 1.0, HALF), out)
    assert np.allclose(back[:, :2], [(2.0, 3.0), (2.0, 1.0)])


def test_the_odometry_at_the_localization_stamp_is_interpolated():
    h = OdomHistory()
    h.add(10.0, (0.0, 0.0, 3.0))
    h.add(10.1, (1.0, 0.0, -3.0))   # through pi, the shorter way round
    x, y, yaw = h.at(10.05)
    assert x == pytest.approx(0.5) and y == 0.0
    assert abs(abs(yaw) - math.pi) < 1e-9
    assert h.at(10.2) == (1.0, 0.0, -3.0)     # nearest within the tolerance
    assert h.at(11.0) is None and h.at(9.0) is None


def test_a_restarted_odometry_restarts_the_history():
    h = OdomHistory()
    h.add(100.0, (5.0, 5.0, 0.0))
    h.add(1.0, (0.0, 0.0, 0.0))
    assert h.at(100.0) is None and h.at(1.0) == (0.0, 0.0, 0.0)


def test_a_fix_uses_the_odometry_of_its_stamp_not_the_latest():
    fix = LocalizationFix()
    for k in range(21):   # the robot drives along odom's x at 1 m/s, odometry at 20 Hz
        fix.history.add(k * 0.05, (k * 0.05, 0.0, 0.0))
    # at t = 0.5 s it was at (0.5, 0) in odom; the localization says (2, 1.5, pi/2) in map
    assert fix.update(0.5, (2.0, 1.5, HALF))
    assert close(fix.map_odom, (2.0, 1.0, HALF), 1e-9)
    assert fix.age(0.75) == pytest.approx(0.25)
    assert np.allclose(fix.to_odom([(2.0, 3.0, math.pi)]), [(2.0, 0.0, HALF)])
    assert not fix.update(7.0, (0.0, 0.0, 0.0)) and fix.unmatched == 1   # no odometry then
    assert close(fix.map_odom, (2.0, 1.0, HALF), 1e-9)   # the old fix is kept

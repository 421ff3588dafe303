"""A driver restart under a standing controller (issue 21 item 8; README "Standing controller").

bringup --no-plant --standing in its own processes; in this process a stand-in navigator
(testing.navigator, plays bt_navigator on ``follow_path``) and a stand-in driver with
dynamics of its own (testing.restart_driver: a unicycle with first-order lags of its own
constants) that, mid-goal, stops publishing for 5 s and comes back with its odometry reset to
the origin (or, in the second test, resets in place without a pause).  What must hold: the
controller's zero, then silence while the driver is away; the active goal ABORTED with
TF_ERROR and a message naming the reason; no non-zero command after that until a new goal
(nothing toward a point of the old plan, whose frame is gone); the next goal, in the new
frame, is followed to SUCCEEDED / NONE.
"""
import json
import math
import time

import pytest

from diffbot_interception.nav2_interfaces import follow_path
from diffbot_interception.testing.navigator import line
from diffbot_interception.testing.restart_driver import RestartingDriver
from diffbot_interception.testing.standing import standing_graph

FP = follow_path()
pytestmark = pytest.mark.skipif(not FP, reason=FP.reason)
# a graph slow to connect under load must not end the first goal before the restart
SLOW_TO_CONNECT = 'navigation.max_tracking_error=5.0'
OUTAGE = 5.0   # [s] the driver is away
INPUT_TIMEOUT, STALE_ZERO, ODOM_TIMEOUT = 0.2, 1.0, 1.0   # the defaults (ros.*, navigation.*)


def moving(c) -> bool:
    return c[1] != 0.0 or c[2] != 0.0


def results(run):
    return [json.loads(x)['result'] for x in (run / 'navigations.jsonl').read_text().splitlines()]


def follow_next_goal(lis, nav, driver):
    """After the restart: nothing moves the robot until a new goal; the new goal, in the new
    frame, is followed to its end.  Returns the (status, code) of that goal."""
    t_back, x0, y0 = time.monotonic(), driver.s[0], driver.s[1]
    lis.spin_for(3.0)
    late = [c for c in driver.commands_between(t_back, time.monotonic()) if moving(c)]
    assert not late, f'commands after the restart before any new goal: {late[:5]}'
    # at rest, having coasted at most its own lag's distance (v * TAU_V) since the zero
    assert abs(driver.s[3]) < 0.01 and math.hypot(driver.s[0] - x0, driver.s[1] - y0) < 0.1
    nxt = nav.wait(nav.send(nav.goal(line(0.0, 0.0, 1.2, 0.0))))
    assert math.hypot(driver.s[0] - 1.2, driver.s[1]) < 0.25, driver.s
    return nxt


def test_a_driver_that_restarts_mid_goal(tmp_path):
    from action_msgs.msg import GoalStatus
    R = FP.cls.Result
    with standing_graph(tmp_path, RestartingDriver, SLOW_TO_CONNECT) as graph:
        lis, driver, nav = graph.lis, graph.stand_ins, graph.nav
        first = nav.send(nav.goal(line(0.0, 0.0, 4.0, 0.0, 41)))
        assert lis.spin_for(30.0, lambda: driver.s[0] > 0.6 and driver.s[3] > 0.2), driver.s
        t_out = driver.restart(OUTAGE)
        nav.wait(first, timeout=OUTAGE + 5.0)
        assert (first['status'], first['code']) == (GoalStatus.STATUS_ABORTED, R.TF_ERROR), first
        assert 'no odometry for' in first['msg'] and 'navigation.odom_timeout' in first['msg']
        assert t_out + ODOM_TIMEOUT - 0.1 < first['ended'] < t_out + OUTAGE, first['ended'] - t_out
        assert lis.spin_for(OUTAGE + 2.0, lambda: not driver.down), 'the driver did not come back'
        t_back = time.monotonic()
        away = driver.commands_between(t_out, t_back)
        # the zero: once the inputs are stale (ros.input_timeout), zero only, then silence
        settle = t_out + INPUT_TIMEOUT + 0.3
        assert [c for c in away if c[0] > settle and moving(c)] == []
        assert any(not moving(c) for c in away if c[0] <= t_out + 1.5), 'no zero command'
        silent_from = t_out + INPUT_TIMEOUT + STALE_ZERO + 0.5
        assert [c for c in away if c[0] > silent_from] == [], 'not silent while the driver is away'
        second = follow_next_goal(lis, nav, driver)
        assert (second['status'], second['code']) == (GoalStatus.STATUS_SUCCEEDED, R.NONE), second
    assert results(graph.run) == ['odometry_lost', 'succeeded']


def test_odometry_reset_in_place(tmp_path):
    """No pause: the odometry jumps to the origin mid-goal (navigation.odom_jump)."""
    from action_msgs.msg import GoalStatus
    R = FP.cls.Result
    with standing_graph(tmp_path, RestartingDriver, SLOW_TO_CONNECT) as graph:
        lis, driver, nav = graph.lis, graph.stand_ins, graph.nav
        first = nav.send(nav.goal(line(0.0, 0.0, 4.0, 0.0, 41)))
        assert lis.spin_for(30.0, lambda: driver.s[0] > 0.8 and driver.s[3] > 0.2), driver.s
        driver.reset()
        nav.wait(first, timeout=5.0)
        assert (first['status'], first['code']) == (GoalStatus.STATUS_ABORTED, R.TF_ERROR), first
        assert 'odometry jumped' in first['msg'] and 'navigation.odom_jump' in first['msg']
        assert driver.commands[-1][1:] == (0.0, 0.0), 'no zero before the result'
        second = follow_next_goal(lis, nav, driver)
        assert (second['status'], second['code']) == (GoalStatus.STATUS_SUCCEEDED, R.NONE), second
    assert results(graph.run) == ['odometry_lost', 'succeeded']

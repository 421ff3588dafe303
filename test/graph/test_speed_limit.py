"""A Nav2 SpeedLimit on ``speed_limit`` caps the next commands of a running controller
(issue 21 item 5): absolute, percentage of limits.v_max / w_max, and 0 = no limit again.

One controller process over Fast DDS; the test process plays the rest of the graph (its
own domain from next_domain()).
"""
import math
import signal
import sys
import time

import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry

from diffbot_interception import nav2_interfaces
from diffbot_interception.core.params import dump_config, load_config
from diffbot_interception.nodes.speed_limit import SPEED_LIMIT_QOS
from diffbot_interception.testing.rosgraph import Listener, next_domain
from diffbot_interception.testing.standin import error_msg, odom_msg

SPEED = nav2_interfaces.speed_limit()
pytestmark = pytest.mark.skipif(not SPEED, reason=SPEED.reason or 'nav2_msgs')
V_MAX, W_MAX = 0.8, 2.0


def _inputs(t):
    return error_msg(t, 2.0, 0.3, 0.0), odom_msg(t, v=0.3, w=0.6)  # far ahead: v and w saturate


def test_a_speed_limit_caps_the_next_commands(spawn, tmp_path):
    domain = next_domain()
    lis = Listener(domain)
    cmds = []
    lis.node.create_subscription(TwistStamped, 'cmd_vel', lambda m: cmds.append(
        (time.monotonic(), m.twist.linear.x, m.twist.angular.z)), 100)
    err_pub = lis.node.create_publisher(PoseStamped, 'tracking_error', 100)
    ref_pub = lis.node.create_publisher(Odometry, 'reference', 100)
    limit_pub = lis.node.create_publisher(SPEED.cls, 'speed_limit', SPEED_LIMIT_QOS)
    cfg = load_config(None, {'ros.mode': 'realtime', 'strategy.name': 'reference',
                             'controller.name': 'kanayama', 'limits.v_max': V_MAX,
                             'limits.w_max': W_MAX})
    params = tmp_path / 'controller.yaml'
    dump_config(cfg, params)
    proc = spawn('controller', [sys.executable, '-m', 'diffbot_interception.nodes.controller_node',
                                '--ros-args', '--params-file', str(params)], domain)

    def feed(until, timeout):
        """Publish inputs at 50 Hz until ``until(latest command)`` or the timeout; the
        commands of that time."""
        start, end = len(cmds), time.monotonic() + timeout
        while time.monotonic() < end:
            for m in _inputs(time.time()):
                (err_pub if isinstance(m, PoseStamped) else ref_pub).publish(m)
            lis.spin_for(0.02)
            if len(cmds) > start and until(cmds[-1]):
                break
        return cmds[start:]

    def limit(value, percentage):
        msg = SPEED.cls()
        msg.speed_limit, msg.percentage = value, percentage
        limit_pub.publish(msg)

    try:
        free = feed(lambda c: c[1] == pytest.approx(V_MAX), 30.0)
        assert free and free[-1][1] == pytest.approx(V_MAX), proc.log_path.read_text()
        # absolute 0.25 m/s: the next commands at 0.25, w scaled with v (curvature kept)
        ratio = free[-1][2] / free[-1][1]
        limit(0.25, False)
        capped = feed(lambda c: abs(c[1] - 0.25) < 1e-9, 10.0)
        assert capped and capped[-1][1] == pytest.approx(0.25), proc.log_path.read_text()
        after = feed(lambda c: False, 0.5)
        assert after and all(abs(v) <= 0.25 + 1e-9 for _, v, _ in after)
        assert all(w / v == pytest.approx(ratio, rel=1e-6) for _, v, w in after)
        # 25 %: v at most 0.2, w at most 0.5
        limit(25.0, True)
        capped = feed(lambda c: abs(c[1] - 0.2) < 1e-9, 10.0)
        after = feed(lambda c: False, 0.5)
        assert capped and after and all(abs(v) <= 0.2 + 1e-9 and abs(w) <= 0.5 + 1e-9
                                        for _, v, w in after), after[:3]
        # a value outside Nav2's range is refused, the limit stays; 0 lifts it
        limit(-1.0, False)
        after = feed(lambda c: False, 0.5)
        assert after and all(abs(v) <= 0.2 + 1e-9 for _, v, _ in after)
        limit(0.0, False)
        free = feed(lambda c: c[1] == pytest.approx(V_MAX), 10.0)
        assert free and free[-1][1] == pytest.approx(V_MAX)
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
        lis.close()
    text = proc.log_path.read_text()
    assert 'speed limit 0.25 m/s' in text and 'speed limit 25 %' in text
    assert 'outside [0, inf m/s]' in text and not math.isnan(ratio)

"""A path follower in realtime (issue 24 item 1): RPP with the plant, and alone fed NaN /odom.

A real bringup (``--mode realtime --processes``, Fast DDS, a domain of its own); the bag read
back with mcap_ros2.  The slow circle of test_followers_graph (radius 1 m at 0.4 m/s, the
robot on it, limits acting); in realtime the controller commands on each fresh /odom
(100 Hz here).  The cross-track bound is test_followers_graph's (0.1 m, reasoned there);
timing-sensitive (a late command is a drift): in conftest's SERIAL group.
"""
import math
import time

import numpy as np
import pytest
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import Float64MultiArray
from test_followers_graph import BOUND, CIRCLE, LIMITS, RADIUS, _sets, cross_track

from diffbot_interception.core.params import dump_config, load_config
from diffbot_interception.core.reference import build_reference
from diffbot_interception.nodes.topics import LATCHED_QOS
from diffbot_interception.testing.bags import odom_states, stamped_commands
from diffbot_interception.testing.rosgraph import Listener, next_domain, run_bringup, start_node
from diffbot_interception.testing.standin import odometry
from diffbot_interception.wire.messages import fill_plan

pytestmark = pytest.mark.timeout(180)


def test_rpp_follows_the_circle_in_realtime_within_the_limits(tmp_path):
    out = tmp_path / 'run'
    proc = run_bringup(out, '--mode', 'realtime', '--processes', '--no-figures', '--controller', 'rpp',
                       '--duration', 4.0, *_sets({**CIRCLE, **LIMITS, 'scenario.dt_control': 0.01}))
    assert proc.returncode == 0, proc.stderr + proc.stdout
    stamps, odom = odom_states(out / 'bag')
    assert len(stamps) > 300, f'{len(stamps)} /odom recorded in 4 s at 100 Hz'
    err = cross_track(odom)
    assert err.max() < BOUND, f'cross-track {err.max():.3f} m at sample {err.argmax()}'
    travelled = np.hypot(*np.diff(odom[:, :2], axis=0).T).sum()
    assert travelled > 1.0, f'the robot drove only {travelled:.2f} m in 4 s'
    cmds = stamped_commands(out / 'bag')
    vw = np.array([cmds[t] for t in sorted(cmds)])
    assert np.isfinite(vw).all()
    assert np.abs(vw[:, 0]).max() <= 0.45 + 1e-12 and np.abs(vw[:, 1]).max() <= 0.8 + 1e-12
    # a command per fresh /odom (the stale-input zeros after the plant stops come on top)
    assert len(cmds) >= 0.9 * len(stamps) and (vw[:, 0] > 0.0).sum() > 200, (len(cmds), len(stamps))
    log = (out / 'logs' / 'controller.log').read_text()
    assert 'follower rpp: following' in log, log


def test_a_nan_odom_never_reaches_the_wheels_in_realtime(tmp_path):
    """A lone realtime controller (RPP) fed by the test at 50 Hz: finite /odom, then NaN for
    0.6 s, then finite again.  The NaN ones are refused (counted), no command is NaN, and
    while only NaN comes the inputs go stale: the watchdog's zeros (ros.input_timeout 0.2 s)."""
    domain = next_domain()
    cfg = load_config(None, {**CIRCLE, 'ros.mode': 'realtime', 'controller.name': 'rpp',
                             'scenario.dt_control': 0.02, 'ros.input_timeout': 0.2})
    params, log = tmp_path / 'controller.yaml', tmp_path / 'controller.log'
    dump_config(cfg, params)
    cmds = []
    with Listener(domain) as lis, start_node('controller_node', domain, params, log=log) as proc:
        node = lis.node
        node.create_subscription(TwistStamped, 'cmd_vel', lambda m: cmds.append(
            (time.monotonic(), m.twist.linear.x, m.twist.angular.z)), 100)
        plan_pub = node.create_publisher(Float64MultiArray, 'reference_plan', LATCHED_QOS)
        odom_pub = node.create_publisher(Odometry, 'odom', 100)
        plan = Float64MultiArray()
        fill_plan(plan, build_reference(cfg).tp, time.time_ns())
        plan_pub.publish(plan)

        def feed(seconds, nan=False):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                pose = (math.nan,) * 3 if nan else (RADIUS, 0.0, math.pi / 2)
                odom_pub.publish(odometry(time.time_ns(), pose, math.nan if nan else 0.3, 0.3))
                lis.spin_for(0.02)

        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not any(v > 0.0 for _, v, _ in cmds):
            feed(0.2)
        assert any(v > 0.0 for _, v, _ in cmds), log.read_text()
        t_nan = time.monotonic()
        feed(0.6, nan=True)
        t_back = time.monotonic()
        feed(0.6)
        proc.stop()
    assert all(math.isfinite(v) and math.isfinite(w) for _, v, w in cmds), 'a NaN command went out'
    spell = [(v, w) for t, v, w in cmds if t_nan + 0.35 < t < t_back]
    assert spell and all(vw == (0.0, 0.0) for vw in spell), spell  # stale: the watchdog's zeros
    assert any(v > 0.0 for t, v, _ in cmds if t > t_back + 0.1), 'no command once /odom was finite again'
    assert 'non-finite /odom ignored' in log.read_text(), log.read_text()

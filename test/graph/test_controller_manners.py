"""Watchdog manners, acceleration limits, stamps and QoS of the realtime nodes (issue 10).

One node process over Fast DDS; the test process plays the rest of the graph.  Run
under the shared lock.
"""
import signal
import sys
import time

import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy

from diffbot_interception.core.params import dump_config, load_config
from diffbot_interception.testing.rosgraph import Listener, next_domain
from diffbot_interception.testing.standin import HOUR, error_msg, odom_msg

NODE = [sys.executable, '-m', 'diffbot_interception.nodes.{}', '--ros-args', '--params-file']


def _start(spawn, tmp_path, node, overrides, domain, *extra, name=None):
    """``node`` with ``overrides``, its log ``<name>.log`` (default the node's)."""
    cfg = load_config(None, {'ros.mode': 'realtime', 'strategy.name': 'reference', **overrides})
    params = tmp_path / f'{name or node}.yaml'
    dump_config(cfg, params)
    args = [a.format(node) for a in NODE] + [str(params), *extra]
    return spawn(name or node, args, domain)


class Feeder:
    """The test side of a lone controller: publishes its inputs, records /cmd_vel."""

    def __init__(self, domain):
        self.domain, self.lis = domain, Listener(domain)
        self.cmds = []
        self.lis.node.create_subscription(TwistStamped, 'cmd_vel', lambda m: self.cmds.append(
            (time.monotonic(), m.twist.linear.x, m.twist.angular.z)), 100)
        self.err = self.lis.node.create_publisher(PoseStamped, 'tracking_error', 100)
        self.ref = self.lis.node.create_publisher(Odometry, 'reference', 100)

    def feed(self, seconds, rate=50.0, error=(0.2, 0.05, 0.02), ahead=0.0):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            t = time.time() + ahead
            self.ref.publish(odom_msg(t, v=0.3, w=0.6))
            self.err.publish(error_msg(t, *error))
            self.lis.spin_for(1.0 / rate)

    def window(self, t0, t1):
        return [c for c in self.cmds if t0 <= c[0] < t1]

    def ready(self, proc):
        """Feed until the controller answers (it has started and matched)."""
        end = time.monotonic() + 30.0
        while time.monotonic() < end and not any(v != 0.0 for _, v, _ in self.cmds):
            self.feed(0.2)
        assert any(v != 0.0 for _, v, _ in self.cmds), proc.log_path.read_text()


@pytest.fixture
def feeder():
    f = Feeder(next_domain())
    yield f
    f.lis.close()


def test_stale_inputs_give_zero_at_most_20_hz_for_a_while_then_silence(spawn, tmp_path, feeder):
    proc = _start(spawn, tmp_path, 'controller_node', {'ros.input_timeout': 0.2,
                                                       'ros.stale_zero_duration': 1.0},
                  feeder.domain)
    feeder.ready(proc)
    feeder.feed(0.5)
    t_stop = time.monotonic()
    feeder.lis.spin_for(2.5)          # inputs stop: zeros, then silence
    t_back = time.monotonic()
    feeder.feed(0.6)                  # fresh inputs: tracking resumes
    t_end = time.monotonic()
    proc.send_signal(signal.SIGINT)
    assert feeder.lis.spin_for(5.0, until=lambda: proc.poll() is not None), \
        'the controller did not end on SIGINT'
    feeder.lis.spin_for(0.3)
    assert proc.wait(timeout=10) == 0
    stale = feeder.window(t_stop + 0.1, t_back)
    zeros = [c for c in stale if c[1] == 0.0 and c[2] == 0.0]
    assert zeros == stale and len(zeros) >= 10, stale[:5]
    gaps = [b[0] - a[0] for a, b in zip(zeros, zeros[1:])]
    assert min(gaps) > 0.04, f'zero sent faster than 20 Hz: {min(gaps):.4f} s apart'
    assert zeros[-1][0] - t_stop < 0.2 + 1.0 + 0.2, 'zero went on beyond ros.stale_zero_duration'
    assert not feeder.window(t_stop + 1.6, t_back), 'not silent after ros.stale_zero_duration'
    resumed = feeder.window(t_back + 0.2, t_end)
    assert resumed and all(v != 0.0 for _, v, _ in resumed), 'tracking did not resume'
    final = feeder.window(t_end, time.monotonic())
    assert final and final[-1][1:] == (0.0, 0.0), 'no final zero on shutdown'


def test_acceleration_limits_use_the_time_between_commands(spawn, tmp_path, feeder):
    """Inputs at 20 Hz while dt_control is 1 ms: each command may change v by a_max x 50 ms."""
    a_max = 1.0
    proc = _start(spawn, tmp_path, 'controller_node',
                  {'controller.name': 'kanayama', 'limits.a_max': a_max, 'limits.alpha_max': 4.0,
                   'scenario.dt_control': 0.001}, feeder.domain)
    feeder.ready(proc)
    feeder.feed(1.0, rate=20.0, error=(-2.0, 0.0, 0.0))  # v_c = v_r + K_x x_e < 0: brake...
    t0 = time.monotonic()
    feeder.feed(1.0, rate=20.0, error=(2.0, 0.0, 0.0))   # ...then a demand far above v
    ramp = [c for c in feeder.window(t0 + 0.1, time.monotonic())]
    steps = [b[1] - a[1] for a, b in zip(ramp, ramp[1:])]
    assert len(steps) > 10
    median = sorted(steps)[len(steps) // 2]
    assert 0.6 * a_max * 0.05 < median < 1.4 * a_max * 0.05, f'median dv {median:.4f} m/s'
    assert max(steps) <= a_max * 0.2 + 1e-9  # capped at ros.input_timeout


def test_a_future_dated_stamp_is_refused_and_tracking_goes_on(spawn, tmp_path, feeder):
    proc = _start(spawn, tmp_path, 'controller_node', {}, feeder.domain)
    feeder.ready(proc)
    feeder.feed(0.3)
    feeder.feed(0.02, rate=50.0, ahead=HOUR)  # one input an hour ahead
    t_future = time.monotonic()
    feeder.feed(1.0)
    after = feeder.window(t_future + 0.3, time.monotonic())
    assert after and all(v != 0.0 for _, v, _ in after), 'the inputs after it were blocked'
    assert 'future-dated' in proc.log_path.read_text()


def _sub_reliability(lis, topic):
    infos = [i for i in lis.node.get_subscriptions_info_by_topic(topic)
             if i.node_name == 'error_transform']
    return infos[0].qos_profile.reliability if infos else None


def test_best_effort_odometry_is_heard_and_qos_overrides_are_accepted(spawn, tmp_path, feeder):
    domain, lis = feeder.domain, feeder.lis
    errors = []
    lis.node.create_subscription(PoseStamped, 'tracking_error', lambda m: errors.append(
        (time.monotonic(), m.header.stamp.sec)), 100)
    odom_pub = lis.node.create_publisher(
        Odometry, 'odom', QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    proc = _start(spawn, tmp_path, 'error_transform_node', {}, domain)

    def feed(seconds, ahead=0.0):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            t = time.time()
            feeder.ref.publish(odom_msg(t, 0.1, 0.0, 0.0, 0.3, 0.6))
            odom_pub.publish(odom_msg(t + ahead))
            lis.spin_for(0.02)
    assert lis.spin_for(20.0, until=lambda: _sub_reliability(lis, '/odom') is not None), \
        'the error transform never subscribed /odom'
    feed(0.2, ahead=HOUR)                       # a future-dated odometry: dropped...
    feed(2.0)                                   # ...and the best-effort ones after it heard
    assert errors, 'best-effort odometry was never heard:\n' + proc.log_path.read_text()
    assert all(abs(sec - time.time()) < 60 for _, sec in errors)
    assert 'future-dated /odom dropped' in proc.log_path.read_text()
    assert _sub_reliability(lis, '/odom') == ReliabilityPolicy.BEST_EFFORT
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10) == 0
    # the standard override parameter is accepted and applied
    over = _start(spawn, tmp_path, 'error_transform_node', {}, domain,
                  '-p', 'qos_overrides./odom.subscription.reliability:=reliable')
    assert lis.spin_for(20.0, until=lambda: _sub_reliability(lis, '/odom') is not None), \
        'the error transform never subscribed /odom'
    assert _sub_reliability(lis, '/odom') == ReliabilityPolicy.RELIABLE, over.log_path.read_text()
    over.send_signal(signal.SIGINT)
    assert over.wait(timeout=10) == 0
    # a misspelt policy or a bad value is refused at start, naming it (the two side by side,
    # each with its own log)
    items = ('qos_overrides./odom.subscription.reliabilty:=reliable',
             'qos_overrides./odom.subscription.reliability:=sometimes')
    bads = [_start(spawn, tmp_path, 'error_transform_node', {}, domain, '-p', item,
                   name=f'error_transform_bad{k}') for k, item in enumerate(items)]
    for item, bad in zip(items, bads):
        assert bad.wait(timeout=30) == 2
        text = bad.log_path.read_text()
        assert item.split(':=')[0] in text and 'Traceback' not in text, text


def test_bringup_passes_qos_overrides_to_the_nodes(tmp_path, spawn, feeder):
    """From --set (or the config file) to every node's params; a topic the graph does not
    have is refused before any node starts."""
    lis, out = feeder.lis, tmp_path / 'run'
    bringup = [sys.executable, '-m', 'diffbot_interception.launch.bringup', '--out', str(out),
               '--no-plant', '--no-record', '--duration', '30', '--domain-id', str(feeder.domain),
               '--set']
    bad = spawn('bad', bringup + ['qos_overrides./odm.subscription.reliability=reliable'],
                feeder.domain)
    assert bad.wait(timeout=60) == 2 and not out.exists()
    assert "no topic /odm in this graph" in bad.log_path.read_text()
    proc = spawn('bringup', bringup + ['qos_overrides./odom.subscription.reliability=reliable'],
                 feeder.domain)
    assert lis.spin_for(40.0, until=lambda: _sub_reliability(lis, '/odom') is not None), \
        'bringup\'s error transform never subscribed /odom'
    assert _sub_reliability(lis, '/odom') == ReliabilityPolicy.RELIABLE, proc.log_path.read_text()
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) == 130

"""Bags another tool wrote: the PyPI package ``rosbags`` (its rosbag2 writer, MCAP storage,
its own CDR serializer) writes a run's topics; our reader lists and decodes them,
``diffbot report`` computes the run's metrics from them, and ``mcap_replay`` plays them
byte for byte to a subscriber over Fast DDS (its own domain, ``next_domain``)."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from diffbot_interception.bag import reader
from diffbot_interception.testing.rosgraph import Listener, next_domain
from diffbot_interception.wire.bag_messages import iter_decoded

pytestmark = pytest.mark.timeout(120)
REPLAY = [sys.executable, '-m', 'diffbot_interception.nodes.replay']
DIFFBOT = [sys.executable, '-m', 'diffbot_interception.tools.cli']
T0 = 1_700_000_000_000_000_000  # [ns] wall clock of the recording (log times)
HZ, SECONDS = 100, 10.0  # the paper scenario's 10 s, sampled as a 100 Hz odometry would be
TYPES = {'/odom': 'nav_msgs/msg/Odometry', '/reference': 'nav_msgs/msg/Odometry',
         '/tracking_error': 'geometry_msgs/msg/PoseStamped',
         '/cmd_vel': 'geometry_msgs/msg/TwistStamped'}
INF = QosTime(sec=9223372036, nsec=854775807)
OFFERED = Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability.VOLATILE,
              INF, INF, QosLiveliness.AUTOMATIC, INF, False)


class Msgs:
    """rosbags' own message classes (its ROS 2 Jazzy type store)."""

    def __init__(self):
        self.store = get_typestore(Stores.ROS2_JAZZY)
        self.t = self.store.types

    def header(self, t_ns, frame):
        sec, nanosec = divmod(t_ns, 1_000_000_000)
        return self.t['std_msgs/msg/Header'](self.t['builtin_interfaces/msg/Time'](sec, nanosec), frame)

    def pose(self, x, y, yaw):
        q = self.t['geometry_msgs/msg/Quaternion'](0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        return self.t['geometry_msgs/msg/Pose'](self.t['geometry_msgs/msg/Point'](x, y, 0.0), q)

    def twist(self, v, w):
        vec = self.t['geometry_msgs/msg/Vector3']
        return self.t['geometry_msgs/msg/Twist'](vec(v, 0.0, 0.0), vec(0.0, 0.0, w))

    def odometry(self, t_ns, x, y, yaw, v, w):
        return self.t['nav_msgs/msg/Odometry'](
            self.header(t_ns, 'odom'), 'base_link',
            self.t['geometry_msgs/msg/PoseWithCovariance'](self.pose(x, y, yaw), np.zeros(36)),
            self.t['geometry_msgs/msg/TwistWithCovariance'](self.twist(v, w), np.zeros(36)))


def circle_run(k):
    """Sample k of a robot closing in on a circle reference (0.5 m/s, 0.5 rad/s):
    (t [s], reference (x, y, yaw, v, w), robot (x, y, yaw), error (x_e, y_e, theta_e))."""
    t = k / HZ
    ref = (math.cos(0.5 * t), math.sin(0.5 * t), 0.5 * t + math.pi / 2, 0.5, 0.5)
    decay = math.exp(-t)
    err = (0.3 * decay, -0.2 * decay, 0.1 * decay)
    robot = (ref[0] - err[0], ref[1] - err[1], ref[2] - err[2])
    return t, ref, robot, err


def write_rosbags_bag(path):
    """Write the run with rosbags; return ``{topic: [cdr bytes, ...]}`` as it stored them."""
    m, stored = Msgs(), {t: [] for t in TYPES}
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {topic: writer.add_connection(topic, type_, typestore=m.store,
                                              offered_qos_profiles=[OFFERED])
                 for topic, type_ in TYPES.items()}
        for k in range(int(SECONDS * HZ) + 1):
            t, ref, robot, err = circle_run(k)
            t_ns = round(t * 1e9)  # lockstep: the stamps are sim time from 0
            msgs = {'/reference': m.odometry(t_ns, *ref),
                    '/odom': m.odometry(t_ns, *robot, 0.5, 0.5),
                    '/tracking_error': m.t['geometry_msgs/msg/PoseStamped'](
                        m.header(t_ns, 'base_link'), m.pose(*err)),
                    '/cmd_vel': m.t['geometry_msgs/msg/TwistStamped'](
                        m.header(t_ns, 'base_link'), m.twist(0.5 + err[0], 0.5 + err[2]))}
            for topic, msg in msgs.items():
                data = bytes(m.store.serialize_cdr(msg, TYPES[topic]))
                writer.write(conns[topic], T0 + t_ns, data)
                stored[topic].append(data)
    return stored


@pytest.fixture
def rosbags_bag(tmp_path):
    path = tmp_path / 'rosbags_run'
    return path, write_rosbags_bag(path)


def test_reader_lists_and_decodes_a_rosbags_bag(rosbags_bag):
    path, stored = rosbags_bag
    n = int(SECONDS * HZ) + 1
    info = reader.topic_info(str(path))
    assert {t: (i.type, i.message_count) for t, i in info.items()} == \
        {t: (type_, n) for t, type_ in TYPES.items()}
    xs = {t: [] for t in TYPES}
    for topic, msg, log_ns, _ in iter_decoded(str(path)):
        xs[topic].append((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, log_ns))
        if topic == '/tracking_error':
            k = len(xs[topic]) - 1
            assert msg.pose.position.x == circle_run(k)[3][0]
    assert all(len(v) == n for v in xs.values())
    assert all(log_ns == T0 + stamp for v in xs.values() for stamp, log_ns in v)


def test_diffbot_report_on_a_rosbags_bag(rosbags_bag, tmp_path, paper_yaml):
    path, _ = rosbags_bag
    out = tmp_path / 'report'
    run = subprocess.run(DIFFBOT + ['report', str(path), '--config', str(paper_yaml),
                                    '--out', str(out), '--no-figures'],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    (entry,) = json.loads((out / 'metrics.json').read_text())['runs']
    samples = [circle_run(k) for k in range(int(SECONDS * HZ) + 1)]
    assert entry['samples'] == len(samples)
    # J_ITSE (27), left rectangles over the recorded samples, from the errors written
    t = np.array([s[0] for s in samples])
    err = np.array([s[3] for s in samples])
    j = float(np.sum(t[:-1] * np.sum(err[:-1] ** 2, axis=1) * np.diff(t)))
    assert entry['J_itse_own'] == pytest.approx(j, rel=1e-9)
    assert entry['control_effort']['v_peak'] == pytest.approx(0.8, abs=1e-9)


def test_mcap_replay_plays_a_rosbags_bag_byte_for_byte(spawn, rosbags_bag):
    path, stored = rosbags_bag
    domain = next_domain()
    got = {t: [] for t in TYPES}
    classes = {'/odom': Odometry, '/reference': Odometry, '/tracking_error': PoseStamped,
               '/cmd_vel': TwistStamped}
    with Listener(domain) as listener:
        for topic, cls in classes.items():
            listener.node.create_subscription(cls, topic, got[topic].append, QoSProfile(depth=2000),
                                              raw=True)
        play = spawn('replay', REPLAY + [str(path), '--rate', '5', '--wait-for-subscribers', '30',
                                         '--start-delay', '1'], domain)
        listener.spin_for(60, until=lambda: play.poll() is not None)
        listener.spin_for(0.5)
        log = play.log_path.read_text()
    assert play.returncode == 0, log
    assert 'warning' not in log
    for topic in TYPES:
        assert got[topic] == stored[topic], topic

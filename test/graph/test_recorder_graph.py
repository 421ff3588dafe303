"""The recorder node in real graphs over Fast DDS (separate processes).

Run as a script, this file is the test publisher: ``python test_recorder_graph.py
publish COUNT RATE [TOPIC ...]`` waits until every topic has a subscriber, publishes
COUNT messages per topic at RATE [Hz], waits for their acknowledgement and exits.
Options: ``--best-effort`` (QoS), ``--offset K`` (payloads K, K+1, ... to tell two
publishers apart), ``--twist`` (geometry_msgs/Twist on every topic), ``--no-wait``
(publish without waiting for a subscriber), ``--hold-at K`` (after K messages per topic
print HOLDING and wait until another publisher is on every topic).  It prints LATCHED
once the latched ``/reference_path`` is out, PUBLISHING when it starts the count.  Each
test claims its own domain (next_domain).
"""
import os
import signal
import subprocess
import sys
import time

import pytest

from diffbot_interception.testing.rosgraph import DATA_ONLY, next_domain

PUBLISHER = os.path.abspath(__file__)
# graph tests: a few seconds alone; a hang fails the test, not the run
pytestmark = pytest.mark.timeout(120)
RECORDER = [sys.executable, '-m', 'diffbot_interception.nodes.recorder_node']
#: Topics of the test publisher: name -> type.
TOPIC_TYPES = {'/odom': 'nav_msgs/msg/Odometry', '/cmd_vel': 'geometry_msgs/msg/Twist',
               '/wheel_states': 'sensor_msgs/msg/JointState'}

def recorder_args(bag, *params):
    """Recorder command line with ``bag_path`` and extra ``name:=value`` parameters."""
    args = RECORDER + ['--ros-args', '-p', f'bag_path:={bag}']
    for param in params:
        args += ['-p', param]
    return args


def publisher_args(count, rate, topics=tuple(TOPIC_TYPES), *options):
    """Test publisher command line (options: see the module docstring)."""
    return [sys.executable, PUBLISHER, 'publish', str(count), str(rate), *topics, *options]


def stop(proc, sig=signal.SIGINT, timeout=15):
    """Send ``sig`` and wait for the exit; returns the exit code."""
    proc.send_signal(sig)
    return proc.wait(timeout=timeout)


def wait_exit(proc, timeout=30):
    """Wait for a process that ends by itself; fail with its log otherwise."""
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f'{proc.args} still running; log:\n{proc.log_path.read_text()}')


def wait_for_log(proc, text, timeout=15):
    """Wait until ``text`` appears in the process log; returns the log."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        log = proc.log_path.read_text()
        if text in log:
            return log
        time.sleep(0.05)
    pytest.fail(f'{text!r} not in log of {proc.args}:\n{proc.log_path.read_text()}')


def wait_for_size(path, size, timeout=30):
    """Wait until the file ``path`` holds at least ``size`` bytes."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists() and path.stat().st_size >= size:
            return
        time.sleep(0.02)
    pytest.fail(f'{path} did not reach {size} bytes in {timeout} s')


def independent_messages(mcap_path):
    """All messages in file order, decoded by mcap_ros2 from our schema text (not rclpy)."""
    from types import SimpleNamespace

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(mcap_path, 'rb') as stream:
        rdr = make_reader(stream, decoder_factories=[DecoderFactory()])
        return [SimpleNamespace(channel=c, schema=s, ros_msg=m, log_time_ns=r.log_time,
                                publish_time_ns=r.publish_time)
                for s, c, r, m in rdr.iter_decoded_messages(log_time_order=False)]


def test_recorded_counts_equal_sent(spawn, tmp_path):
    domain = next_domain()
    bag = tmp_path / 'bag'
    publisher = spawn('publisher', publisher_args(150, 200, [*TOPIC_TYPES, '/reference_path']),
                      domain)
    wait_for_log(publisher, 'LATCHED')  # the latched path is out before the recorder starts
    recorder = spawn('recorder', recorder_args(bag, DATA_ONLY), domain)
    assert wait_exit(publisher) == 0, publisher.log_path.read_text()
    assert stop(recorder) == 0, recorder.log_path.read_text()
    msgs = independent_messages(bag / 'bag_0.mcap')
    by_topic = {}
    for m in msgs:
        by_topic.setdefault(m.channel.topic, []).append(m)
    assert {t: len(v) for t, v in by_topic.items()} == {
        **{t: 150 for t in TOPIC_TYPES}, '/reference_path': 1}
    assert len(by_topic['/reference_path'][0].ros_msg.poses) == 5
    latched_qos = by_topic['/reference_path'][0].channel.metadata['offered_qos_profiles']
    assert 'durability: transient_local' in latched_qos
    for topic, type_str in TOPIC_TYPES.items():
        assert by_topic[topic][0].schema.name == type_str
        assert by_topic[topic][0].schema.encoding == 'ros2msg'
        assert 'offered_qos_profiles' in by_topic[topic][0].channel.metadata
    assert [m.ros_msg.pose.pose.position.x for m in by_topic['/odom']] == list(range(150))
    assert [m.ros_msg.linear.x for m in by_topic['/cmd_vel']] == list(range(150))
    assert all(m.log_time_ns >= m.publish_time_ns > 0 for m in msgs)
    import yaml
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['message_count'] == 451
    assert '/odom: 150 received' in recorder.log_path.read_text()


def test_sigkill_then_repair_keeps_complete_chunks(spawn, tmp_path):
    domain = next_domain()
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    from diffbot_interception.bag.repair import repair_bag
    bag = tmp_path / 'bag'
    recorder = spawn('recorder', recorder_args(bag, 'recorder.chunk_size:=4096',
                                               'recorder.flush_period:=100.0', DATA_ONLY),
                     domain)
    publisher = spawn('publisher', publisher_args(5000, 500, ['/odom']), domain)
    wait_for_log(publisher, 'PUBLISHING')
    wait_for_size(bag / 'bag_0.mcap', 4 * 4096)  # a few chunks are written (~0.5 s of data)
    recorder.kill()
    recorder.wait(timeout=10)
    publisher.kill()
    assert not (bag / 'metadata.yaml').exists()
    in_complete_chunks = 0
    with open(bag / 'bag_0.mcap', 'rb') as stream:
        try:
            for record in StreamReader(stream).records:
                in_complete_chunks += isinstance(record, Message)
        except Exception:  # noqa: BLE001  (the cut end of the file)
            pass
    report = repair_bag(str(bag))
    assert not report.was_complete and (bag / 'bag_0.mcap.orig').exists()
    assert report.messages >= in_complete_chunks > 0
    xs = [m.ros_msg.pose.pose.position.x for m in independent_messages(bag / 'bag_0.mcap')]
    assert xs == list(range(report.messages))
    import yaml
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == report.messages


def test_unwritable_path_reports_and_keeps_running(spawn, tmp_path):
    domain = next_domain()
    blocker = tmp_path / 'not_a_dir'
    blocker.write_text('a file where the bag directory should be')
    recorder = spawn('recorder', recorder_args(blocker / 'bag'), domain)
    log = wait_for_log(recorder, 'cannot write bag')
    assert str(blocker) in log and 'Not a directory' in log
    publisher = spawn('publisher', publisher_args(50, 200, ['/odom']), domain)
    assert wait_exit(publisher) == 0
    assert recorder.poll() is None, 'recorder died'
    assert stop(recorder) == 0
    assert '/odom: 50 received' in recorder.log_path.read_text()


def test_disk_full_while_recording_keeps_node_alive(tmp_path, monkeypatch, capfd):
    """In-process graph (a domain of its own): a write failing with ENOSPC stops only the bag."""
    domain = next_domain()
    import errno

    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from diffbot_interception.nodes.recorder_node import RecorderNode
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    executor = SingleThreadedExecutor(context=ctx)
    try:
        rec = RecorderNode(context=ctx, parameter_overrides=[
            Parameter('bag_path', value=str(tmp_path / 'bag')),
            Parameter('recorder.chunk_size', value=1024)])

        def full(*_):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        rec.recording.writer._file.stream.write = full
        pub_node = rclpy.create_node('disk_full_publisher', context=ctx)
        pub = pub_node.create_publisher(Odometry, '/odom', 100)
        executor.add_node(rec)
        executor.add_node(pub_node)

        def spin_until(cond, timeout=10.0):
            end = time.monotonic() + timeout
            while not cond() and time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
            assert cond()
        spin_until(lambda: '/odom' in rec.counts and pub.get_subscription_count() > 0)
        for _i in range(30):
            pub.publish(Odometry())
        spin_until(lambda: rec.counts['/odom'] == 30)
        assert rec.recording.error.errno == errno.ENOSPC and rec.recording.writer is None
        rec.close()
        err = capfd.readouterr().err
        assert err.count('cannot write bag') == 1
        assert 'No space left on device' in err and str(tmp_path / 'bag') in err
        assert '/odom: 30 received' in err
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=ctx)


def _publisher_options(argv):
    """The test publisher's command line (see the module docstring)."""
    import argparse
    parser = argparse.ArgumentParser()
    parser.add_argument('count', type=int)
    parser.add_argument('rate', type=float)
    parser.add_argument('topics', nargs='*', default=list(TOPIC_TYPES))
    parser.add_argument('--best-effort', action='store_true')
    parser.add_argument('--offset', type=int, default=0)
    parser.add_argument('--twist', action='store_true')
    parser.add_argument('--no-wait', action='store_true')
    parser.add_argument('--hold-at', type=int, default=None)
    return parser.parse_args(argv)


def _hold(node, pubs) -> float:
    """``--hold-at``: wait until another publisher is on every topic; the seconds it took."""
    print('HOLDING', flush=True)
    t0 = time.monotonic()
    while any(node.count_publishers(t) < 2 for t in pubs):
        if time.monotonic() > t0 + 30:
            raise SystemExit('no second publisher')
        time.sleep(0.01)
    return time.monotonic() - t0


def _publish(argv):
    """Test publisher (see the module docstring); payloads are offset + index."""
    import rclpy
    from geometry_msgs.msg import PoseStamped, Twist
    from nav_msgs.msg import Odometry, Path
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    args = _publisher_options(argv)
    topics = args.topics or list(TOPIC_TYPES)

    def make(topic, i):
        x = float(args.offset + i)
        if topic == '/cmd_vel' or args.twist:
            msg = Twist()
            msg.linear.x = x
        elif topic == '/wheel_states':
            msg = JointState(name=['left', 'right'], position=[x, -x])
        else:
            msg = Odometry(child_frame_id='base_link')
            msg.pose.pose.position.x = x
        return msg

    rclpy.init()
    node = rclpy.create_node('test_publisher')
    if '/reference_path' in topics:  # latched, published before anyone listens
        topics = [t for t in topics if t != '/reference_path']
        latched = node.create_publisher(Path, '/reference_path', QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        latched.publish(Path(poses=[PoseStamped() for _ in range(5)]))
        print('LATCHED', flush=True)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT
                     if args.best_effort else ReliabilityPolicy.RELIABLE)
    classes = {'/cmd_vel': Twist, '/wheel_states': JointState}
    pubs = {t: node.create_publisher(Twist if args.twist else classes.get(t, Odometry), t, qos)
            for t in topics}
    end = time.monotonic() + 15
    while not args.no_wait and any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > end:
            raise SystemExit('no subscriber')
        time.sleep(0.02)
    print('PUBLISHING', flush=True)
    start = time.monotonic()
    for i in range(args.count):
        if i == args.hold_at:
            start += _hold(node, pubs)
        for topic, pub in pubs.items():
            pub.publish(make(topic, i))
        time.sleep(max(0.0, start + (i + 1) / args.rate - time.monotonic()))
    if not args.best_effort and not args.no_wait:
        for pub in pubs.values():
            pub.wait_for_all_acked(Duration(seconds=5))
    else:
        time.sleep(0.5)  # let the last samples go out
    print('DONE', args.count, flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__' and sys.argv[1:2] == ['publish']:
    _publish(sys.argv[2:])

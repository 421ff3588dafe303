"""``mcap_replay`` as ``ros2 bag play`` (Jazzy): rate, start offset, filters, namespace,
the control services, QoS overrides, cut and unreadable files.

Real processes over Fast DDS: the replay is a subprocess; the subscriber is this test
process's own rclpy context (``Listener``) that stamps each message as it arrives.  Each
test claims its own domain (``next_domain``).
"""
import signal
import subprocess
import sys
import time

import pytest
from geometry_msgs.msg import Twist
from mcap.records import Message
from mcap.stream_reader import StreamReader
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from diffbot_interception.bag.writer import BagWriter
from diffbot_interception.nodes import replay
from diffbot_interception.testing.rosgraph import Listener, next_domain

pytestmark = pytest.mark.timeout(120)
REPLAY = [sys.executable, '-m', 'diffbot_interception.nodes.replay']
T0 = 1_700_000_000_000_000_000  # [ns]
RELIABLE = QoSProfile(depth=1000)


def odom(x):
    msg = Odometry()
    msg.pose.pose.position.x = float(x)
    return msg


def twist(x):
    msg = Twist()
    msg.linear.x = float(x)
    return msg


class Received:
    """Messages of one topic as they arrive: ``(x, monotonic time)``."""

    def __init__(self, listener, topic, msg_type=Odometry, qos=RELIABLE):
        self.items = []
        get = (lambda m: m.pose.pose.position.x) if msg_type is Odometry else \
            (lambda m: m.linear.x)
        listener.node.create_subscription(
            msg_type, topic, lambda m: self.items.append((get(m), time.monotonic())), qos)

    @property
    def xs(self):
        return [x for x, _ in self.items]


def finish(listener, proc, timeout=60):
    """Spin until the replay ends by itself; returns its log (fails if it hangs or fails)."""
    listener.spin_for(timeout, until=lambda: proc.poll() is not None)
    listener.spin_for(0.3)  # the last messages in flight
    log = proc.log_path.read_text()
    assert proc.poll() == 0, log
    return log


def call(listener, name, timeout=15.0):
    """Call a std_srvs/Trigger service; return ``(success, message, sent, answered)`` [s]."""
    client = listener.node.create_client(Trigger, name)
    assert client.wait_for_service(timeout_sec=timeout), f'no service {name}'
    sent = time.monotonic()
    future = client.call_async(Trigger.Request())
    assert listener.spin_for(timeout, until=future.done), f'{name}: no answer'
    answered = time.monotonic()
    listener.node.destroy_client(client)
    return future.result().success, future.result().message, sent, answered


def wait_publishers(listener, topics, timeout=20.0):
    ok = listener.spin_for(timeout, until=lambda: all(
        listener.node.get_publishers_info_by_topic(t) for t in topics))
    assert ok, f'no publisher on {topics}'


def replay_topics(listener, namespace):
    """The topics the replay node publishes (None before its node is discovered)."""
    node = listener.node
    if ('mcap_replay', namespace) not in node.get_node_names_and_namespaces():
        return None
    names = node.get_publisher_names_and_types_by_node('mcap_replay', namespace)
    return {t for t, _ in names} - {'/rosout', '/parameter_events'}


def write_bag(path, seconds, hz, topics=('/odom',), **kw):
    """A bag of ``topics`` at ``hz`` for ``seconds`` (Odometry, x = sample index)."""
    n = int(round(seconds * hz)) + 1
    with BagWriter(path, **kw) as writer:
        for i in range(n):
            for topic in topics:
                msg = twist(i) if topic.startswith('/cmd') else odom(i)
                writer.write_msg(topic, msg, T0 + int(round(i * 1e9 / hz)))
        files = [path / name for name in writer.files]
    return n, files


def test_rate_two_plays_a_ten_second_bag_in_five(spawn, tmp_path):
    domain = next_domain()
    n, _ = write_bag(tmp_path / 'bag', seconds=10.0, hz=20)
    with Listener(domain) as listener:
        got = Received(listener, '/odom')
        # --start-delay: the subscription also matches the publisher before the first message
        # (else the first one can come late, by a reliable retransmission)
        play = spawn('replay', REPLAY + [str(tmp_path / 'bag'), '--rate', '2',
                                         '--wait-for-subscribers', '30', '--start-delay', '1'],
                     domain)
        finish(listener, play)
    assert got.xs == list(range(n))
    span = got.items[-1][1] - got.items[0][1]
    print(f'10 s bag at --rate 2: first to last message received in {span:.3f} s')
    assert span == pytest.approx(5.0, rel=0.02)


def test_offset_filters_namespace_remap_and_start_paused(spawn, tmp_path):
    domain = next_domain()
    topics = ('/odom', '/cmd_vel', '/other', '/diag/a')
    write_bag(tmp_path / 'bag', seconds=2.0, hz=50, topics=topics)
    with Listener(domain) as listener:
        odom_r1, cmd_r1 = Received(listener, '/r1/odom'), Received(listener, '/r1/cmd_replayed', Twist)
        others = [Received(listener, t) for t in ('/r1/other', '/r1/diag/a', '/odom', '/r1/cmd_vel')]
        play = spawn('replay', REPLAY + [
            str(tmp_path / 'bag'), '--start-offset', '1', '--exclude-topics', '/other',
            '--exclude-regex', '/diag/.*', '--namespace', '/r1', '--remap', '/cmd_vel:=/cmd_replayed',
            '--rate', '2', '--start-paused', '--wait-for-subscribers', '30'], domain)
        wait_publishers(listener, ['/r1/odom', '/r1/cmd_replayed'])
        expected = {'/r1/odom', '/r1/cmd_replayed'}
        assert listener.spin_for(20, until=lambda: replay_topics(listener, '/r1') == expected)
        listener.spin_for(0.5)
        assert replay_topics(listener, '/r1') == expected, 'a filtered-out topic has a publisher'
        assert call(listener, '/r1/mcap_replay/is_paused')[0]
        listener.spin_for(1.0)
        assert odom_r1.items == [], 'played while started paused'
        assert call(listener, '/r1/mcap_replay/resume')[0]
        log = finish(listener, play)
    assert odom_r1.xs == cmd_r1.xs == list(range(50, 101)), 'from 1 s into the bag'
    assert all(o.items == [] for o in others)
    assert 'published 102 messages' in log


def test_pause_resume_toggle_play_next_and_stop(spawn, tmp_path):
    domain = next_domain()
    write_bag(tmp_path / 'bag', seconds=6.0, hz=5)  # 31 messages, 0.2 s apart
    srv = '/mcap_replay/'
    with Listener(domain) as listener:
        got = Received(listener, '/odom')
        play = spawn('replay', REPLAY + [str(tmp_path / 'bag'), '--start-paused',
                                         '--wait-for-subscribers', '30'], domain)
        assert call(listener, srv + 'is_paused')[0]
        listener.spin_for(0.5)
        assert got.items == []
        for _ in range(3):
            assert call(listener, srv + 'play_next')[0]
        listener.spin_for(0.5)
        assert got.xs == [0, 1, 2], 'one message per play_next, no more'
        success, message, sent, _ = call(listener, srv + 'toggle_paused')
        assert success and message == 'playing'
        assert not call(listener, srv + 'play_next')[0], 'play_next only while paused'
        assert listener.spin_for(5.0, until=lambda: len(got.items) >= 4)
        # bag time was moved to message 2 by play_next: message 3 is due 0.2 s after resuming
        assert 0.15 <= got.items[3][1] - sent <= 0.45
        listener.spin_for(0.5)
        assert call(listener, srv + 'pause')[0]
        paused, message, _, _ = call(listener, srv + 'is_paused')
        assert paused and message.startswith('paused at ') and message.endswith(' s into the bag')
        assert 0.6 <= float(message.split()[2]) <= 6.0, message
        listener.spin_for(0.1)
        held = len(got.items)
        listener.spin_for(1.0)
        assert len(got.items) == held < 31, 'pause holds'
        assert call(listener, srv + 'resume')[0]
        assert listener.spin_for(5.0, until=lambda: len(got.items) >= held + 3)
        assert call(listener, srv + 'stop')[0]
        log = finish(listener, play)
    count = len(got.items)
    assert got.xs == list(range(count)) and count < 31
    assert f'published {count} messages' in log


def test_qos_profile_overrides(spawn, tmp_path):
    domain = next_domain()
    write_bag(tmp_path / 'bag', seconds=0.1, hz=10, topics=('/odom', '/other'))
    overrides = tmp_path / 'qos.yaml'
    overrides.write_text('/odom:\n  history: keep_last\n  depth: 3\n  reliability: best_effort\n'
                         '  durability: transient_local\n/not_in_bag:\n  depth: 1\n')
    with Listener(domain) as listener:
        play = spawn('replay', REPLAY + [str(tmp_path / 'bag'), '--start-paused',
                                         '--qos-profile-overrides-path', str(overrides)], domain)
        wait_publishers(listener, ['/odom', '/other'])
        (odom_pub,) = listener.node.get_publishers_info_by_topic('/odom')
        (other_pub,) = listener.node.get_publishers_info_by_topic('/other')
        assert odom_pub.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        assert odom_pub.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert other_pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE, 'as recorded'
        assert other_pub.qos_profile.durability == DurabilityPolicy.VOLATILE
        assert call(listener, '/mcap_replay/stop')[0]
        log = finish(listener, play)
    assert log.count('warning') == 1 and '/not_in_bag is not a topic of the bag' in log


def _readable_messages(path):
    """Messages an independent reader (mcap's StreamReader) gets from a file before it breaks."""
    count = 0
    with open(path, 'rb') as stream:
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                count += isinstance(record, Message)
        except Exception:  # noqa: BLE001  (the cut end)
            pass
    return count


def test_cut_bag_plays_its_readable_part_with_one_warning(spawn, tmp_path):
    domain = next_domain()
    bag = tmp_path / 'bag'
    n, (file_,) = write_bag(bag, seconds=3.0, hz=100, compression='none', chunk_size=4096)
    size = file_.stat().st_size
    with open(file_, 'r+b') as stream:
        stream.truncate(int(size * 0.6) + 7)  # mid-chunk, as a killed recorder leaves it
    readable = _readable_messages(file_)
    assert 0 < readable < n
    with Listener(domain) as listener:
        got = Received(listener, '/odom')
        play = spawn('replay', REPLAY + [str(bag), '--rate', '4', '--wait-for-subscribers', '30'],
                     domain)
        log = finish(listener, play)
        assert got.xs == list(range(readable))
        warnings = [line for line in log.splitlines() if 'warning' in line]
        assert len(warnings) == 1 and str(file_) in warnings[0] and 'bytes' in warnings[0], log
        assert f'published {readable} messages' in log and 'Traceback' not in log
        looped = spawn('looped', REPLAY + [str(bag), '--rate', '8', '--loop'], domain)
        assert listener.spin_for(30.0, until=lambda: len(got.items) >= 3 * readable)
        looped.send_signal(signal.SIGINT)
        assert looped.wait(timeout=15) == 0
    log = looped.log_path.read_text()
    assert sum('warning' in line for line in log.splitlines()) == 1, 'one warning, not one a pass'


def test_nothing_readable_is_a_clear_error(tmp_path):
    one_chunk = tmp_path / 'one_chunk'
    _, (file_,) = write_bag(one_chunk, seconds=0.5, hz=100, chunk_size=1 << 20)
    with open(file_, 'r+b') as stream:
        stream.truncate(300)  # inside the only chunk
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'\x00' * 100)
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    for path, words in ((one_chunk, [str(file_), 'nothing readable', 'byte']),
                        (junk, [str(junk), 'not an MCAP file']), (empty, [str(empty), 'empty'])):
        run = subprocess.run(REPLAY + [str(path)], capture_output=True, text=True, timeout=60)
        assert run.returncode == 2, run.stderr
        assert run.stderr.count('\n') == 1 and 'Traceback' not in run.stderr, run.stderr
        assert run.stderr.startswith('mcap_replay: error: ')
        for word in words:
            assert word in run.stderr


def test_bad_options_exit_2_naming_the_option(tmp_path, capsys):
    write_bag(tmp_path / 'bag', seconds=1.0, hz=10, topics=('/odom', '/other'))
    bag = str(tmp_path / 'bag')
    bad_qos = tmp_path / 'bad.yaml'
    bad_qos.write_text('/odom: {depth: 5, reliability: sometimes}\n')
    for args, words in (
            (['--qos-profile-overrides-path', str(bad_qos)], ['bad.yaml', '/odom.reliability']),
            (['--qos-profile-overrides-path', str(tmp_path / 'none.yaml')], ['none.yaml']),
            (['--start-offset', '5'], ['--start-offset', 'past']),
            (['--exclude-regex', '('], ['--exclude-regex']),
            (['--namespace', '/1x'], ['--namespace']),
            (['--exclude', '/odom', '/other'], ['no messages to play']),
            (['--clock', '50', '--clock-rate', '20'], ['--clock'])):
        assert replay.main([bag] + args) == 2, args
        err = capsys.readouterr().err
        assert err.count('\n') == 1 and all(w in err for w in words), (args, err)
    for option, value in (('--start-offset', '-1'), ('--start-offset', 'inf'), ('--rate', '0'),
                          ('--rate', 'nan'), ('--rate', 'inf'), ('--clock', '-5')):
        with pytest.raises(SystemExit) as info:
            replay.main([bag, option, value])
        assert info.value.code == 2
        assert f'argument {option}' in capsys.readouterr().err.replace('-r/--rate', '--rate')

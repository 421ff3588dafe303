"""The recorder's bookkeeping without a ROS graph: sequence gaps, repeats, limits, QoS checks.

The limits are exercised on real filesystems (a 1 MiB tmpfs for the free-space floor);
the bags are read back with the independent ``mcap_ros2`` decoder.
"""
import pytest
from mcap_ros2.reader import read_ros2_messages
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

from diffbot_interception.bag import reader
from diffbot_interception.bag.qos import adapt_request_qos, request_refuses
from diffbot_interception.bag.recording import Recording
from diffbot_interception.bag.sequences import PublisherSequences
from diffbot_interception.bag.space import RESERVE_NAME, free_bytes
from diffbot_interception.wire.bag_messages import deserialize

T0 = 1_700_000_000_000_000_000  # [ns]


def feed(numbers, publishers=1):
    seqs = PublisherSequences(lambda: publishers)
    return [seqs.add(n) for n in numbers], seqs.missed


def test_one_publisher_gaps_are_counted():
    assert feed([1, 2, 3, 4]) == ([0, 0, 0, 0], 0)
    assert feed([5, 6, 9, 10, 20]) == ([0, 0, 2, 0, 9], 11)
    assert feed([0, None, 0]) == ([0, 0, 0], 0)  # not supported by the middleware


def test_two_interleaved_publishers_give_no_false_gaps():
    """One at 100 when the other starts at 1: comparing neighbours would report 99s."""
    a, b = list(range(100, 400)), list(range(1, 301))
    merged = [n for pair in zip(a, b) for n in pair]
    assert feed(merged, publishers=2)[1] == 0
    assert feed(a[:50] + merged[100:], publishers=2)[1] == 0


def test_two_publishers_real_gaps_are_counted():
    a = [n for n in range(100, 200) if n not in (150, 151, 152)]  # 3 lost
    b = [n for n in range(1, 101) if n != 40]                     # 1 lost
    merged = [n for pair in zip(a, b) for n in pair] + b[len(a):]
    assert feed(merged, publishers=2)[1] == 4


def test_publisher_replaced_and_publishers_leaving():
    count = {'n': 2}
    seqs = PublisherSequences(lambda: count['n'])
    for n in range(1, 50):
        seqs.add(n)
        seqs.add(n + 500)
    count['n'] = 1  # the one at 549 left; a new one replaces the other
    for n in range(1, 30):
        seqs.add(n)
    assert seqs.missed == 0
    seqs.add(35)
    assert seqs.missed == 5


def test_request_qos_matches_mixed_offers():
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    best = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    request = adapt_request_qos([reliable])
    assert request.reliability == ReliabilityPolicy.RELIABLE
    assert request_refuses(request, [reliable, best])  # a best-effort publisher came
    mixed = adapt_request_qos([reliable, best])
    assert mixed.reliability == ReliabilityPolicy.BEST_EFFORT
    assert not request_refuses(mixed, [reliable, best])
    held = adapt_request_qos([latched])
    assert held.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert request_refuses(held, [latched, reliable])
    assert not request_refuses(adapt_request_qos([latched, reliable]), [latched, reliable])


class Offer:
    """What get_publishers_info_by_topic returns, for Recording.add_topic."""

    qos_profile = QoSProfile(depth=10)
    topic_type_hash = 'RIHS01_0'


def payload(i):
    msg = Odometry()
    msg.pose.pose.position.x = float(i)
    return serialize_message(msg)


def info(i, source=None):
    t = T0 + i * 1_000_000
    return {'received_timestamp': t, 'source_timestamp': source or t - 1000,
            'publication_sequence_number': i + 1}


def test_overlap_drops_the_repeats_of_two_subscriptions(tmp_path):
    errors = []
    rec = Recording(str(tmp_path / 'bag'), errors.append)
    rec.add_topic('/odom', 'nav_msgs/msg/Odometry', [Offer()])
    for i in range(10):
        assert rec.record('/odom', payload(i), info(i))
    rec.start_overlap('/odom')
    for i in range(10, 20):  # both subscriptions deliver these
        assert rec.record('/odom', payload(i), info(i))
        assert not rec.record('/odom', payload(i), info(i))
    rec.end_overlap('/odom')
    for i in range(20, 30):
        assert rec.record('/odom', payload(i), info(i))
    lines = rec.close()
    assert lines[0] == '/odom: 30 received' and not errors
    xs = [m.ros_msg.pose.pose.position.x for m in read_ros2_messages(
        str(tmp_path / 'bag' / 'bag_0.mcap'))]
    assert xs == [float(i) for i in range(30)]


def test_total_size_cap_closes_the_bag_and_reports_once(tmp_path):
    errors = []
    bag = tmp_path / 'bag'
    rec = Recording(str(bag), errors.append, compression='none', chunk_size=4096,
                    max_bag_size=40_000, max_total_size=150_000)
    rec.add_topic('/odom', 'nav_msgs/msg/Odometry', [Offer()])
    for i in range(2000):
        rec.record('/odom', payload(i), info(i))
    assert len(errors) == 1 and 'recorder.max_total_size = 150000 bytes' in errors[0]
    assert rec.writer is None and rec.counts['/odom'] == 2000
    files = reader.mcap_files(str(bag))
    assert len(files) >= 3 and all(reader.has_summary(f) for f in files)
    assert sum(p.stat().st_size for p in bag.glob('*.mcap')) <= 150_000 + 4 * 4096
    assert not (bag / RESERVE_NAME).exists()
    n = sum(reader.topic_counts(str(bag)).values())
    xs = [deserialize('nav_msgs/msg/Odometry', m.data).pose.pose.position.x
          for m in reader.iter_raw(str(bag))]
    assert xs == [float(i) for i in range(n)] and 100 < n < 2000
    assert rec.close()[-1].startswith('bag closed early (the bag reached')


def test_free_space_floor_on_a_real_filesystem(tmpfs):
    """1 MiB tmpfs, floor 600 KiB: stops with ~600 KiB free, bag complete without repair."""
    mnt = tmpfs('1m')
    errors = []
    rec = Recording(str(mnt / 'bag'), errors.append, compression='none', chunk_size=8192,
                    min_free_space=600 * 1024)
    rec.add_topic('/odom', 'nav_msgs/msg/Odometry', [Offer()])
    for i in range(3000):
        rec.record('/odom', payload(i), info(i))
    assert len(errors) == 1 and 'fell below recorder.min_free_space' in errors[0]
    assert rec.writer is None and not rec.error
    assert 600 * 1024 - 3 * 8192 <= free_bytes(mnt) <= 600 * 1024 + 64 * 1024
    path = mnt / 'bag' / 'bag_0.mcap'
    assert reader.has_summary(str(path)) and (mnt / 'bag' / 'metadata.yaml').exists()
    xs = [m.ros_msg.pose.pose.position.x for m in read_ros2_messages(str(path))]
    assert xs == [float(i) for i in range(len(xs))] and 200 < len(xs) < 3000


def test_bad_settings_and_paths_report_once(tmp_path):
    errors = []
    rec = Recording('', errors.append)
    assert errors == ['cannot write bag: parameter bag_path is required; recording stopped, '
                      'the graph keeps running']
    assert rec.close()[-1] == 'bag not written'
    (tmp_path / 'file').write_text('x')
    rec = Recording(str(tmp_path / 'file' / 'bag'), errors.append)
    assert len(errors) == 2 and 'Not a directory' in errors[1]
    with pytest.raises(KeyError):
        rec.record('/never_added', b'', {})

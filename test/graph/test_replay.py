"""``mcap_replay``: command line, rosbag2-style input, and real round trips.

The graph tests run the recorder, the test publisher of ``test_recorder_graph.py``
and the replay as separate processes over Fast DDS. Each test claims its own domain
(``next_domain``).
"""
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mcap.writer import Writer
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from diffbot_interception.bag import msgdefs, qos, reader
from diffbot_interception.bag.writer import BagWriter
from diffbot_interception.nodes import replay
from diffbot_interception.testing.rosgraph import DATA_ONLY, next_domain
from diffbot_interception.wire.bag_messages import deserialize, iter_decoded

PUBLISHER = str(Path(__file__).with_name('test_recorder_graph.py'))
# graph tests: a few seconds alone; a hang fails the test, not the run
pytestmark = pytest.mark.timeout(120)
RECORDER = [sys.executable, '-m', 'diffbot_interception.nodes.recorder_node']
REPLAY = [sys.executable, '-m', 'diffbot_interception.nodes.replay']
T0 = 1_700_000_000_000_000_000  # [ns]


def finish(proc, timeout=30):
    """Wait for a process that ends by itself; returns its log (fails if it hangs)."""
    try:
        code = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f'{proc.args} still running:\n{proc.log_path.read_text()}')
    log = proc.log_path.read_text()
    assert code == 0, log
    return log


def interrupt(proc):
    """SIGINT a recorder and wait for its clean exit."""
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=15) == 0, proc.log_path.read_text()


def per_topic(bag):
    """``{topic: [(data, log_time_ns), ...]}`` in file order."""
    out = {}
    for raw in reader.iter_raw(str(bag), log_time_order=False):
        out.setdefault(raw.topic, []).append((raw.data, raw.log_time_ns))
    return out


def test_help_and_bad_input(capsys, tmp_path):
    with pytest.raises(SystemExit) as info:
        replay.main(['--help'])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert all(opt in out for opt in (
        '--rate', '--loop', '--topics', '--remap', '--clock', '--start-offset', '--regex',
        '--exclude-topics', '--exclude', '--exclude-regex', '--namespace', '--start-paused',
        '--qos-profile-overrides-path'))
    assert replay.main([str(tmp_path / 'missing_bag')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'missing_bag' in err
    assert replay.main([str(tmp_path), '--remap', 'nonsense']) == 2
    assert 'error' in capsys.readouterr().err


def test_reads_rosbag2_style_bag(tmp_path):
    """Schemas and channels outside chunks, a rosbag2 file name, Humble integer QoS."""
    bag = tmp_path / 'rosbag2_2024_05_01-12_00_00'
    bag.mkdir()
    name = 'rosbag2_2024_05_01-12_00_00_0.mcap'
    with open(bag / name, 'wb') as stream:
        writer = Writer(stream, use_chunking=False)
        writer.start(profile='ros2', library='rosbag2')
        schema = writer.register_schema('nav_msgs/msg/Odometry', 'ros2msg',
                                        msgdefs.full_definition('nav_msgs/msg/Odometry').encode())
        humble = '- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n'
        channel = writer.register_channel('/odom', 'cdr', schema,
                                          {'offered_qos_profiles': humble})
        for i in (2, 0, 1):
            msg = Odometry()
            msg.pose.pose.position.x = float(i)
            writer.add_message(channel, T0 + i, serialize_message(msg), T0 + i)
        writer.finish()
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(
        {'rosbag2_bagfile_information': {'version': 8, 'relative_file_paths': [name]}}))
    assert reader.topic_counts(str(bag)) == {'/odom': 3}
    xs = [m.msg.pose.pose.position.x for m in iter_decoded(str(bag))]
    assert xs == [0.0, 1.0, 2.0]  # log-time order
    profile = qos.qos_from_yaml(reader.topic_info(str(bag))['/odom'].offered_qos_profiles)
    assert profile.reliability == ReliabilityPolicy.RELIABLE
    assert profile.durability == DurabilityPolicy.TRANSIENT_LOCAL


def test_round_trip_same_messages_same_order(spawn, tmp_path):
    domain = next_domain()
    first, second = tmp_path / 'first', tmp_path / 'second'
    rec1 = spawn('recorder1', RECORDER + ['--ros-args', '-p', f'bag_path:={first}', '-p', DATA_ONLY], domain)
    pub = spawn('publisher', [sys.executable, PUBLISHER, 'publish', '100', '200'], domain)
    finish(pub)
    interrupt(rec1)
    rec2 = spawn('recorder2', RECORDER + ['--ros-args', '-p', f'bag_path:={second}', '-p', DATA_ONLY],
                 domain)
    play = spawn('replay', REPLAY + [str(first), '--wait-for-subscribers', '15'], domain)
    log = finish(play)
    assert 'published 300 messages' in log
    interrupt(rec2)
    recorded, replayed = per_topic(first), per_topic(second)
    assert set(recorded) == set(replayed) == {'/odom', '/cmd_vel', '/wheel_states'}
    for topic in recorded:
        assert [d for d, _ in replayed[topic]] == [d for d, _ in recorded[topic]], topic
    span = [(v[-1][1] - v[0][1]) * 1e-9 for v in (recorded['/odom'], replayed['/odom'])]
    assert 0.8 * span[0] <= span[1] <= span[0] + 2.0


def test_rate_topics_remap_and_clock(spawn, tmp_path):
    domain = next_domain()
    source, out = tmp_path / 'source', tmp_path / 'out'
    with BagWriter(source) as writer:
        for i in range(50):
            odom = Odometry()
            odom.pose.pose.position.x = float(i)
            writer.write_msg('/odom', odom, T0 + i * 10_000_000)
            writer.write_msg('/clock', Clock(), T0 + i * 10_000_000)
            writer.write_msg('/other', Odometry(), T0 + i * 10_000_000)
    rec = spawn('recorder', RECORDER + ['--ros-args', '-p', f'bag_path:={out}',
                                        '-p', 'topics:=[/odom_replayed, /clock]'], domain)
    play = spawn('replay', REPLAY + [str(source), '--rate', '2', '--topics', '/odom', '/clock',
                                     '--remap', '/odom:=/odom_replayed', '--clock',
                                     '--wait-for-subscribers', '15', '--start-delay', '0.5'], domain)
    assert 'published 50 messages' in finish(play)
    interrupt(rec)
    got = per_topic(out)
    assert set(got) == {'/odom_replayed', '/clock'}  # only the recorder's `topics`
    xs = [deserialize('nav_msgs/msg/Odometry', d).pose.pose.position.x
          for d, _ in got['/odom_replayed']]
    assert xs == [float(i) for i in range(50)]
    span = (got['/odom_replayed'][-1][1] - got['/odom_replayed'][0][1]) * 1e-9
    # 0.49 s recorded, played at rate 2 (0.245 s; ignoring the rate gives 0.49 s): a coarse
    # check through the recorder, whose first message can come tens of ms late under load
    # (seen: 0.1997 s); test_replay_parity times a 10 s bag to 2 %
    assert 0.15 <= span <= 0.35
    stamps = [deserialize('rosgraph_msgs/msg/Clock', d).clock for d, _ in got['/clock']]
    ns = [s.sec * 10**9 + s.nanosec for s in stamps]
    assert len(ns) >= 5 and ns == sorted(ns) and T0 <= ns[0] and ns[-1] <= T0 + 490_000_000


def test_split_bag_replays_whole_and_in_order(spawn, tmp_path):
    """A bag split into several files plays as one: every message, in log-time order."""
    domain = next_domain()
    source, out = tmp_path / 'source', tmp_path / 'out'
    with BagWriter(source, compression='none', chunk_size=4096, max_file_size=40_000) as writer:
        for i in range(200):
            odom = Odometry()
            odom.pose.pose.position.x = float(i)
            writer.write_msg('/odom', odom, T0 + i * 5_000_000)
        files = writer.files
    assert len(files) >= 3
    rec = spawn('recorder', RECORDER + ['--ros-args', '-p', f'bag_path:={out}'], domain)
    play = spawn('replay', REPLAY + [str(source), '--wait-for-subscribers', '15'], domain)
    assert 'published 200 messages' in finish(play)
    interrupt(rec)
    xs = [deserialize('nav_msgs/msg/Odometry', d).pose.pose.position.x
          for d, _ in per_topic(out)['/odom']]
    assert xs == [float(i) for i in range(200)]


def test_replay_defaults_to_localhost_discovery(tmp_path):
    domain = next_domain()
    from test_recorder_edges import discovery_ports, multicast_port
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        writer.write_msg('/odom', Odometry(), T0)
    args = REPLAY + [str(bag), '--wait-for-subscribers', '30']
    assert multicast_port(domain) not in discovery_ports(args, tmp_path, 'unset', domain)
    assert multicast_port(domain) in discovery_ports(args, tmp_path, 'subnet', domain, 'SUBNET')

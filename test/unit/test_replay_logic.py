"""The pure parts of ``mcap_replay``: topic filter, names, play clock, player, QoS
overrides, the survey of a cut bag (no ROS graph; ``test_replay_parity.py`` has those)."""
import os
import threading
import time
from collections import namedtuple

import pytest
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, ReliabilityPolicy

from diffbot_interception.bag import playback, qos_overrides, survey
from diffbot_interception.bag.player import Player
from diffbot_interception.bag.scan import BagError
from diffbot_interception.bag.writer import BagWriter

T0 = 1_700_000_000_000_000_000  # [ns]
Raw = namedtuple('Raw', 'topic log_time_ns')


def test_allow_topic_follows_rosbag2_jazzy():
    allow, rx = playback.allow_topic, playback.compile_regex
    assert allow('/a')
    assert not allow('/a', exclude_topics=['/a'])
    assert not allow('/diag/x', exclude_regex=rx('/diag.*'))
    assert allow('/x/diag', exclude_regex=rx('/diag'))  # a whole match, not a search
    assert allow('/a', topics=['/a']) and not allow('/b', topics=['/a'])
    assert allow('/b', topics=['/a'], regex=rx('/b')), 'listed or matched: either suffices'
    assert not allow('/a', topics=['/a'], exclude_topics=['/a']), 'exclusion wins'
    assert not allow('/a', regex=rx('/a'), exclude_regex=rx('/.*'))
    with pytest.raises(ValueError, match='--exclude-regex'):
        rx('(', '--exclude-regex')


def test_names_remap_then_namespace():
    remaps = playback.parse_remaps(['odom:=/odom_replayed', '/a:=b'])
    assert remaps == {'/odom': '/odom_replayed', '/a': '/b'}
    ns = playback.check_namespace('robot1/')
    assert ns == '/robot1'
    assert playback.output_name('/odom', remaps, ns) == '/robot1/odom_replayed'
    assert playback.output_name('/x', remaps, '') == '/x'
    for bad in ('/1robot', '/a b', '/a//b'):
        with pytest.raises(ValueError, match='--namespace'):
            playback.check_namespace(bad)
    with pytest.raises(ValueError, match='A:=B'):
        playback.parse_remaps(['nonsense'])


def test_play_clock_pauses_resumes_and_jumps():
    wall = [10.0]
    clock = playback.PlayClock(1_000, rate=2.0, now=lambda: wall[0])
    wall[0] += 1.0
    assert clock.bag_now() == 1_000 + 2_000_000_000
    clock.pause()
    wall[0] += 5.0
    assert clock.bag_now() == 1_000 + 2_000_000_000 and clock.wall_until(5 * 10**9) is None
    clock.resume()
    wall[0] += 0.5
    assert clock.bag_now() == 1_000 + 3_000_000_000
    assert clock.wall_until(1_000 + 5_000_000_000) == pytest.approx(1.0)
    clock.jump(7)
    assert clock.bag_now() == 7
    with pytest.raises(ValueError):
        playback.PlayClock(0, rate=0.0)


def _messages(times_s):
    return [Raw('/a', T0 + int(t * 1e9)) for t in times_s]


def test_player_keeps_the_spacing_at_rate_and_skips_before_the_start():
    got = []
    player = Player(lambda raw: got.append((raw.log_time_ns, time.monotonic())), rate=4.0)
    begin = time.monotonic()
    assert player.play(_messages([0.0, 0.4, 0.8, 1.2, 1.6]), T0 + int(0.4e9))
    assert [t for t, _ in got] == [T0 + int(s * 1e9) for s in (0.4, 0.8, 1.2, 1.6)]
    offsets = [w - begin for _, w in got]  # bag time starts at 0.4 s: 0, 0.1, 0.2, 0.3 s
    assert offsets == pytest.approx([0.0, 0.1, 0.2, 0.3], abs=0.03)


def test_bag_time_starts_at_the_bags_start_not_at_the_first_played_message():
    """As rosbag2: with a filter, the first played message waits its offset into the bag."""
    got = []
    player = Player(lambda raw: got.append(time.monotonic()), rate=2.0)
    begin = time.monotonic()
    assert player.play(_messages([0.6, 0.8]), T0)
    assert [w - begin for w in got] == pytest.approx([0.3, 0.4], abs=0.03)


def test_clock_option_parses_as_ros2_bag_play():
    from diffbot_interception.nodes.replay import build_parser
    parse = build_parser().parse_args
    assert playback.clock_hz(parse(['bag']).clock, None) is None
    assert playback.clock_hz(parse(['bag', '--clock']).clock, None) == 100.0
    assert playback.clock_hz(parse(['bag', '--clock', '40']).clock, None) == 40.0
    assert playback.clock_hz(parse(['bag', '--clock', '--clock-rate', '25']).clock, 25.0) == 25.0
    args = parse(['bag', '--exclude', '/a', '/b', '-x', '/diag.*', '-e', '/o.*'])
    assert (args.exclude_topics, args.exclude_regex, args.regex) == (['/a', '/b'], '/diag.*', '/o.*')


def test_player_pause_play_next_resume():
    got, clocks = [], []
    player = Player(lambda raw: got.append(raw.log_time_ns), rate=1.0, start_paused=True,
                    publish_clock=clocks.append, clock_period=0.02)
    assert not player.play_next(timeout=0.1), 'no pass yet: nothing to publish'
    thread = threading.Thread(target=player.play, args=(_messages([0.0, 0.1, 0.2, 5.0]), T0))
    thread.start()
    time.sleep(0.3)
    assert got == [] and player.is_paused()
    assert set(clocks) == {T0}, 'paused: /clock repeats the frozen time'
    assert player.play_next() and player.play_next()
    assert got == [T0, T0 + 100_000_000]
    assert player.clock.bag_now() == T0 + 100_000_000, 'play-next moves bag time to the message'
    assert not player.toggle_paused()
    assert not player.play_next(), 'only while paused'
    time.sleep(0.3)
    assert got[-1] == T0 + 200_000_000 and len(got) == 3, 'resumed at the recorded spacing'
    player.pause()
    assert player.play_next() and got[-1] == T0 + 5 * 10**9, 'play-next does not wait 4.8 s'
    thread.join(timeout=2)
    assert not thread.is_alive()
    player.finish()
    assert not player.play_next(), 'after the last message'


def test_player_stop_ends_a_paused_pass():
    player = Player(lambda raw: None, rate=1.0, start_paused=True)
    result = []
    thread = threading.Thread(target=lambda: result.append(player.play(_messages([0, 1]), T0)))
    thread.start()
    time.sleep(0.1)
    player.stop()
    thread.join(timeout=2)
    assert result == [False]


def test_qos_overrides_in_rosbag2_format():
    text = '''
/odom:
  history: keep_last
  depth: 5
  reliability: best_effort
  durability: transient_local
  deadline: {sec: 1, nsec: 500}
  liveliness: automatic
  avoid_ros_namespace_conventions: false
cmd_vel:
  history: keep_all
'''
    parsed = qos_overrides.parse_overrides(text)
    assert set(parsed) == {'/odom', '/cmd_vel'}
    odom = qos_overrides.to_profile(parsed['/odom'])
    assert (odom.history, odom.depth) == (HistoryPolicy.KEEP_LAST, 5)
    assert odom.reliability == ReliabilityPolicy.BEST_EFFORT
    assert odom.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert odom.liveliness == LivelinessPolicy.AUTOMATIC
    assert odom.deadline.nanoseconds == 1_000_000_500
    cmd = qos_overrides.to_profile(parsed['/cmd_vel'])
    assert cmd.history == HistoryPolicy.KEEP_ALL
    assert cmd.reliability == ReliabilityPolicy.RELIABLE, 'unwritten keys: rclpy defaults'


@pytest.mark.parametrize('text, words', [
    ('/odom: {depth: 5, reliability: sometimes}', ['/odom.reliability', 'best_effort']),
    ('/odom: {depth: -1}', ['/odom.depth', '>= 0']),
    ('/odom: {depth: 5, deadline: {sec: 1}}', ['/odom.deadline', 'nsec']),
    ('/odom: {depth: 5, colour: red}', ['/odom', "'colour'", 'durability']),
    ('/odom: {reliability: reliable}', ['/odom', 'history and/or depth']),
    ('/odom: 5', ['/odom', 'mapping']),
    ('- /odom', ['mapping of topic names']),
    ('/odom: {depth: [', ['not YAML']),
])
def test_bad_qos_overrides_name_the_topic_and_key(text, words):
    with pytest.raises(ValueError) as info:
        qos_overrides.parse_overrides(text, source='qos.yaml')
    assert str(info.value).startswith('qos.yaml')
    for word in words:
        assert word in str(info.value)


def _bag(path, n=400, chunk_size=4096):
    with BagWriter(path, compression='none', chunk_size=chunk_size) as writer:
        for i in range(n):
            odom = Odometry()
            odom.pose.pose.position.x = float(i)
            writer.write_msg('/odom', odom, T0 + i * 10_000_000)
        return [path / name for name in writer.files]


def test_survey_reports_where_a_cut_file_ends(tmp_path):
    files = _bag(tmp_path / 'bag')
    whole = survey.survey(tmp_path / 'bag')
    assert whole.cuts == [] and whole.start_ns == T0 and whole.end_ns == T0 + 399 * 10_000_000
    name = str(files[0])
    size = os.path.getsize(name)
    with open(name, 'r+b') as stream:
        stream.truncate(size // 2)
    cut_survey = survey.survey(tmp_path / 'bag')
    (cut,) = cut_survey.cuts
    assert cut.file == name and 0 < cut.valid_bytes < size // 2 and cut.total_bytes == size // 2
    assert 0 < cut.messages < 400 and 'cut short' in cut.reason
    assert cut_survey.start_ns == T0 and cut_survey.end_ns == cut.last_log_time_ns
    line = survey.describe_cut(cut, cut_survey.start_ns)
    assert name in line and f'{cut.valid_bytes:,}' in line and '\n' not in line


def test_survey_refuses_a_file_with_nothing_readable(tmp_path):
    files = _bag(tmp_path / 'bag', n=50, chunk_size=1 << 20)  # one chunk
    name = str(files[0])
    with open(name, 'r+b') as stream:
        stream.truncate(200)
    with pytest.raises(BagError, match='nothing readable') as info:
        survey.survey(tmp_path / 'bag')
    assert name in str(info.value) and 'byte' in str(info.value)
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'not an mcap file at all')
    with pytest.raises(BagError, match='junk.mcap: not an MCAP file'):
        survey.survey(junk)
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    with pytest.raises(BagError, match='empty.mcap: empty file'):
        survey.survey(empty)


def test_a_topic_of_a_type_not_installed_is_skipped_with_a_warning(tmp_path):
    """As rosbag2's player ("Ignoring a topic"): the rest of the bag still plays."""
    from diffbot_interception.nodes import replay
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        writer.add_topic('/custom', 'their_msgs/msg/Widget', definition='int32 a', type_hash='')
        writer.write('/custom', b'\x00\x01\x00\x00\x05\x00\x00\x00', T0)
        writer.write_msg('/odom', Odometry(), T0 + 1)
    plan = replay._plan(replay.build_parser().parse_args([str(bag)]))
    assert list(plan['topics']) == ['/odom']
    assert plan['warnings'] == ['not playing /custom: cannot import message class '
                                'their_msgs/msg/Widget (type not installed)']
    with pytest.raises(BagError, match='no topic of an installed message type'):
        replay._plan(replay.build_parser().parse_args([str(bag), '--topics', '/custom']))

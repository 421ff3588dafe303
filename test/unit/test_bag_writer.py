"""Bag writing, reading and repair without a ROS graph.

Every bag written here is read back with the independent ``mcap_ros2`` decoder,
which parses our schema text: a decoded message proves the definitions are right.
"""
import errno
import os

import pytest
import yaml
from geometry_msgs.msg import Twist
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock

from diffbot_interception.bag import msgdefs, qos, reader, repair
from diffbot_interception.bag.qos import qos_profiles_yaml
from diffbot_interception.bag.writer import BagWriter
from diffbot_interception.wire.bag_messages import iter_decoded

T0 = 1_700_000_000_000_000_000  # [ns]


def decoded(mcap_path):
    """``[(topic, schema name, message, log_time, publish_time)]`` by mcap_ros2."""
    with open(mcap_path, 'rb') as stream:
        rdr = make_reader(stream, decoder_factories=[DecoderFactory()])
        return [(c.topic, s.name, m, r.log_time, r.publish_time)
                for s, c, r, m in rdr.iter_decoded_messages(log_time_order=False)]


def write_sample(bag, n=300, **kwargs):
    """Odometry, Twist and Clock at 1 kHz [log time], publish time 1 us earlier."""
    with BagWriter(bag, **kwargs) as writer:
        for i in range(n):
            t = T0 + i * 1_000_000
            odom = Odometry(child_frame_id='base_link')
            odom.header.frame_id = 'odom'
            odom.pose.pose.position.x = 0.5 * i
            odom.pose.covariance[35] = float(i)
            writer.write_msg('/odom', odom, t, t - 1000)
            twist = Twist()
            twist.angular.z = -0.25 * i
            writer.write_msg('/cmd_vel', twist, t, t - 1000)
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(i * 1_000_000, 10**9)
            writer.write_msg('/clock', clock, t)
        return writer.counts


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_independent_reader_decodes_everything(tmp_path, compression):
    counts = write_sample(tmp_path / 'bag', compression=compression, chunk_size=8192)
    assert counts == {'/odom': 300, '/cmd_vel': 300, '/clock': 300}
    msgs = decoded(tmp_path / 'bag' / 'bag_0.mcap')
    assert len(msgs) == 900
    odom = [m for m in msgs if m[0] == '/odom']
    assert {m[1] for m in odom} == {'nav_msgs/msg/Odometry'}
    assert [m[2].pose.pose.position.x for m in odom] == [0.5 * i for i in range(300)]
    assert odom[7][2].pose.covariance[35] == 7.0 and odom[7][2].child_frame_id == 'base_link'
    assert odom[7][2].header.frame_id == 'odom'
    assert odom[7][3] - odom[7][4] == 1000
    twist = [m[2].angular.z for m in msgs if m[0] == '/cmd_vel']
    assert twist == [-0.25 * i for i in range(300)]
    clock = [m for m in msgs if m[0] == '/clock']
    assert clock[299][2].clock.nanosec == 299_000_000 and clock[5][3] == clock[5][4]


def test_file_layout_matches_rosbag2(tmp_path):
    write_sample(tmp_path / 'bag', n=50)
    with open(tmp_path / 'bag' / 'bag_0.mcap', 'rb') as stream:
        rdr = make_reader(stream)
        assert rdr.get_header().profile == 'ros2'
        summary = rdr.get_summary()
        metadata = list(rdr.iter_metadata())
    assert summary.statistics.message_count == 150 and len(summary.chunk_indexes) >= 1
    assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == {'nav_msgs/msg/Odometry', 'geometry_msgs/msg/Twist',
                            'rosgraph_msgs/msg/Clock'}
    odom = schemas['nav_msgs/msg/Odometry']
    text = odom.data.decode()
    assert odom.encoding == 'ros2msg'
    assert text.startswith(open(msgdefs.msg_file_path('nav_msgs/msg/Odometry')).read())
    assert '\n' + '=' * 80 + '\nMSG: std_msgs/Header\n' in text
    headers = [ln for ln in text.splitlines() if ln.startswith('MSG: ')]
    assert len(headers) == len(set(headers)) == 9
    assert all('/msg/' not in h for h in headers)
    for channel in summary.channels.values():
        assert channel.message_encoding == 'cdr'
        offers = yaml.safe_load(channel.metadata['offered_qos_profiles'])
        assert offers[0]['reliability'] == 'reliable'
        assert offers[0]['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
        assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
    assert metadata[0].name == 'rosbag2' and 'serialized_metadata' in metadata[0].metadata


def test_metadata_yaml_version_9(tmp_path):
    write_sample(tmp_path / 'bag', n=40)
    info = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    info = info['rosbag2_bagfile_information']
    assert list(info) == ['version', 'storage_identifier', 'duration', 'starting_time',
                          'message_count', 'topics_with_message_count', 'compression_format',
                          'compression_mode', 'relative_file_paths', 'files', 'custom_data',
                          'ros_distro']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy' and info['custom_data'] == {}
    assert info['compression_format'] == '' and info['compression_mode'] == ''
    assert info['message_count'] == 120 and info['duration']['nanoseconds'] == 39_000_000
    assert info['starting_time']['nanoseconds_since_epoch'] == T0
    assert info['relative_file_paths'] == ['bag_0.mcap']
    assert info['files'][0]['message_count'] == 120 and info['files'][0]['path'] == 'bag_0.mcap'
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    odom = topics['/odom']
    assert odom['message_count'] == 40
    assert odom['topic_metadata']['type'] == 'nav_msgs/msg/Odometry'
    assert odom['topic_metadata']['serialization_format'] == 'cdr'
    assert odom['topic_metadata']['type_description_hash'] == msgdefs.type_hash(
        'nav_msgs/msg/Odometry')
    assert odom['topic_metadata']['offered_qos_profiles'][0]['history'] == 'keep_last'


def test_parse_dependencies_handles_msg_syntax():
    text = '\n'.join([
        '# comment mentioning geometry_msgs/Pose', '', 'Header header',
        'geometry_msgs/Point[] points', 'Pose[10] poses', 'Twist[<=3] twists',
        'string<=8 name', 'wstring<=2[] names', 'uint8 MODE_A=1  # constant',
        'int32 x 5', 'float64[] values [1.0, 2.0]', '  nav_msgs/msg/Odometry odom',
        'string greeting "a # not a comment"'])
    assert msgdefs.parse_dependencies(text, 'geometry_msgs') == [
        'geometry_msgs/Point', 'geometry_msgs/Pose', 'geometry_msgs/Twist',
        'nav_msgs/Odometry', 'std_msgs/Header']


def test_definitions_of_all_graph_types_decode(tmp_path):
    types = ['nav_msgs/msg/Path', 'sensor_msgs/msg/JointState', 'geometry_msgs/msg/PoseStamped',
             'geometry_msgs/msg/TwistStamped', 'rosgraph_msgs/msg/Clock', 'nav_msgs/msg/Odometry']
    with BagWriter(tmp_path / 'bag') as writer:
        for i, type_str in enumerate(types):
            writer.write_msg(f'/t{i}', msgdefs.message_class(type_str)(), T0 + i)
    assert [m[1] for m in decoded(tmp_path / 'bag' / 'bag_0.mcap')] == types


def test_qos_yaml_from_rclpy_profile():
    from rclpy.qos import DurabilityPolicy, QoSProfile
    text = qos_profiles_yaml([QoSProfile(depth=7, durability=DurabilityPolicy.TRANSIENT_LOCAL)])
    assert text.startswith('- history: keep_last\n  depth: 7\n  reliability: reliable\n'
                           '  durability: transient_local\n  deadline:\n')
    profile = qos.qos_from_yaml(text)
    assert profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos.qos_from_yaml('').durability == DurabilityPolicy.VOLATILE


def test_existing_bag_is_not_overwritten(tmp_path):
    write_sample(tmp_path / 'bag', n=1)
    with pytest.raises(FileExistsError):
        BagWriter(tmp_path / 'bag')
    with pytest.raises(ValueError):
        BagWriter(tmp_path / 'other', compression='gzip')


def test_disk_full_raises_and_close_does_not_hang(tmp_path, monkeypatch):
    writer = BagWriter(tmp_path / 'bag', chunk_size=1024)

    def full(*_):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(writer._file.stream, 'write', full)
    with pytest.raises(OSError) as info:
        for i in range(100):
            writer.write_msg('/odom', Odometry(), T0 + i)
    assert info.value.errno == errno.ENOSPC
    with pytest.raises(OSError):
        writer.close()
    assert writer.closed


def stream_reader_messages(data):
    """(topic, log_time) of the messages mcap's own StreamReader gets from ``data``.

    It yields a chunk's messages only once the whole chunk is read and decompressed,
    so on a cut file these are the messages of the complete chunks.
    """
    import io

    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader
    channels, out = {}, []
    try:
        for record in StreamReader(io.BytesIO(data)).records:
            if isinstance(record, Channel):
                channels[record.id] = record.topic
            elif isinstance(record, Message):
                out.append((channels[record.channel_id], record.log_time))
    except Exception:  # noqa: BLE001  (the cut end)
        pass
    return out


@pytest.mark.parametrize('cut', [0.3, 0.5, 0.93])
def test_repair_truncated_file_keeps_complete_chunks(tmp_path, cut):
    bag = tmp_path / 'bag'
    write_sample(bag, n=400, chunk_size=4096)
    path = bag / 'bag_0.mcap'
    data = path.read_bytes()
    size = int(len(data) * cut)
    path.write_bytes(data[:size])
    (bag / 'metadata.yaml').unlink()
    expected = stream_reader_messages(data[:size])
    counts = {}
    for topic, _ in expected:
        counts[topic] = counts.get(topic, 0) + 1
    assert reader.topic_counts(str(bag)) == counts  # reads without a summary too
    report = repair.repair_bag(str(bag))
    assert report.messages == len(expected) > 0 and not report.was_complete
    assert 'cut short' in report.stop_reason or report.stop_reason == 'data end'  # in summary
    assert (bag / 'bag_0.mcap.orig').read_bytes() == data[:size]
    assert [(m[0], m[3]) for m in decoded(path)] == expected
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == len(expected)
    again = repair.repair_bag(str(path))
    assert again.was_complete and again.messages == len(expected)


def test_repair_cli_errors_are_one_line(tmp_path, capsys):
    assert repair.repair_main([str(tmp_path / 'missing')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'missing' in err
    (tmp_path / 'junk.mcap').write_bytes(b'not an mcap file at all')
    assert repair.repair_main([str(tmp_path / 'junk.mcap')]) == 2
    assert 'not an MCAP file' in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        repair.repair_main(['--help'])
    assert info.value.code == 0 and 'BAG' in capsys.readouterr().out


def test_reader_helpers(tmp_path):
    write_sample(tmp_path / 'bag', n=20)
    raw = list(reader.iter_raw(str(tmp_path / 'bag'), topics=['/odom']))
    assert len(raw) == 20 and raw[0].type == 'nav_msgs/msg/Odometry'
    msgs = list(iter_decoded(str(tmp_path / 'bag' / 'bag_0.mcap'), topics=['/cmd_vel']))
    assert msgs[3].msg.angular.z == -0.75
    info = reader.topic_info(str(tmp_path / 'bag'))
    assert info['/clock'].type == 'rosgraph_msgs/msg/Clock' and info['/clock'].message_count == 20
    with pytest.raises(reader.BagError):
        reader.topic_counts(str(tmp_path / 'nothing'))

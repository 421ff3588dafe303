"""Split bags, full disks and in-place repair, without a ROS graph.

Bags are read back file by file with the independent ``mcap_ros2`` decoder; the
full-disk tests write into a real 1 MiB tmpfs until the kernel refuses.
"""
import errno
import os

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry

from diffbot_interception.bag import reader, repair
from diffbot_interception.bag.reader import is_sealed
from diffbot_interception.bag.writer import BagWriter

T0 = 1_700_000_000_000_000_000  # [ns]


def decoded(mcap_path):
    """``[(topic, x, log_time)]`` of one file by mcap_ros2, in file order."""
    with open(mcap_path, 'rb') as stream:
        rdr = make_reader(stream, decoder_factories=[DecoderFactory()])
        out = []
        for _, c, r, m in rdr.iter_decoded_messages(log_time_order=False):
            x = m.pose.pose.position.x if c.topic != '/cmd' else m.linear.x
            out.append((c.topic, x, r.log_time))
        return out


def odom(x):
    msg = Odometry(child_frame_id='base_link')
    msg.pose.pose.position.x = float(x)
    return msg


def write_split(bag, n=2000, **kwargs):
    """``n`` Odometry messages 1 ms apart on /odom, x = index; returns what was written."""
    with BagWriter(bag, chunk_size=4096, **kwargs) as writer:
        for i in range(n):
            writer.write_msg('/odom', odom(i), T0 + i * 1_000_000)
        return writer.files


def metadata(bag):
    return yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def data_end(path):
    """Where a finished file's summary starts (its footer's ``summary_start``) [bytes]."""
    tail = path.read_bytes()[-37:]
    assert tail[0] == 0x02  # footer record
    return int.from_bytes(tail[9:17], 'little')


def test_split_by_size_gives_complete_files_listed_in_metadata(tmp_path):
    bag = tmp_path / 'bag'
    files = write_split(bag, max_file_size=300_000, compression='none')
    assert len(files) >= 4 and files == [f'bag_{i}.mcap' for i in range(len(files))]
    info = metadata(bag)
    assert info['relative_file_paths'] == files == [f['path'] for f in info['files']]
    assert sorted(os.listdir(bag)) == sorted(files + ['metadata.yaml'])
    xs = []
    for entry in info['files']:
        path = bag / entry['path']
        with open(path, 'rb') as stream:
            summary = make_reader(stream).get_summary()  # each file has its own summary
        assert summary.statistics.message_count == entry['message_count'] > 0
        assert entry['starting_time']['nanoseconds_since_epoch'] == \
            summary.statistics.message_start_time
        msgs = decoded(path)
        assert len(msgs) == entry['message_count']
        xs += [x for _, x, _ in msgs]
        if entry is not info['files'][-1]:  # split at the limit, +- a chunk and a message
            assert 300_000 - 4096 - 1000 <= data_end(path) <= 300_000 + 3000
    assert xs == [float(i) for i in range(2000)]  # nothing lost, nothing twice
    assert info['message_count'] == 2000
    assert info['topics_with_message_count'][0]['message_count'] == 2000


def test_split_by_duration(tmp_path):
    bag = tmp_path / 'bag'
    files = write_split(bag, n=1000, max_file_duration=0.25)
    info = metadata(bag)
    assert len(files) == 4
    spans = [f['duration']['nanoseconds'] for f in info['files']]
    assert all(s <= 250_000_000 for s in spans) and spans[0] == 250_000_000
    assert [f['message_count'] for f in info['files']] == [251, 251, 251, 247]


def test_reader_merges_split_files_in_log_time_order(tmp_path):
    """/cmd is written 5 ms late (as a recorder draining one queue after another):
    files overlap at their edges, and still come out in log-time order."""
    from geometry_msgs.msg import Twist
    bag = tmp_path / 'bag'
    with BagWriter(bag, chunk_size=2048, max_file_size=8000) as writer:
        for i in range(600):
            writer.write_msg('/odom', odom(i), T0 + i * 1_000_000)
            if i >= 5:
                cmd = Twist()
                cmd.linear.x = float(i - 5)
                writer.write_msg('/cmd', cmd, T0 + (i - 5) * 1_000_000 + 1)
        files = writer.files
    assert len(files) > 11  # bag_10 and up must come after bag_9
    raw = list(reader.iter_raw(str(bag)))
    times = [m.log_time_ns for m in raw]
    assert times == sorted(times) and len(raw) == 600 + 595
    (bag / 'metadata.yaml').unlink()
    assert reader.mcap_files(str(bag)) == [str(bag / f) for f in files]
    assert [m.log_time_ns for m in reader.iter_raw(str(bag))] == times
    counts = reader.topic_counts(str(bag))
    assert counts == {'/odom': 600, '/cmd': 595}


def test_repair_of_split_bag_repairs_the_cut_file_only(tmp_path):
    bag = tmp_path / 'bag'
    files = write_split(bag, max_file_size=300_000, compression='none')
    assert len(files) >= 3
    before = {f: (bag / f).read_bytes() for f in files[:-1]}
    last = bag / files[-1]
    data = last.read_bytes()
    last.write_bytes(data[:len(data) // 2])  # a crash in the last file
    (bag / 'metadata.yaml').unlink()
    report = repair.repair_bag(str(bag))
    assert [f.mode for f in report.files] == ['complete'] * (len(files) - 1) + ['rewritten']
    assert {f: (bag / f).read_bytes() for f in files[:-1]} == before
    xs = [x for f in files for _, x, _ in decoded(bag / f)]
    assert xs == [float(i) for i in range(len(xs))] and report.messages == len(xs)
    info = metadata(bag)
    assert info['relative_file_paths'] == files and info['message_count'] == len(xs)


def test_repair_in_place_seals_without_a_copy(tmp_path):
    bag = tmp_path / 'bag'
    write_split(bag, n=800)
    path = bag / 'bag_0.mcap'
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * 0.6)])
    report = repair.repair_bag(str(bag), in_place=True)
    assert report.files[0].mode == 'sealed' and not (bag / 'bag_0.mcap.orig').exists()
    assert is_sealed(path) and path.stat().st_size == report.files[0].valid_bytes + 50
    xs = [x for _, x, _ in decoded(path)]
    assert xs == [float(i) for i in range(report.messages)] and 0 < report.messages < 800
    assert metadata(bag)['message_count'] == report.messages
    again = repair.repair_bag(str(bag))  # room for a copy now: a full summary
    assert again.files[0].mode == 'rewritten' and again.messages == report.messages
    assert reader.has_summary(str(path))


def test_failed_write_is_cut_back_and_sealed(tmp_path, monkeypatch):
    """A write that stops half way (ENOSPC after a partial write) leaves whole records."""
    from diffbot_interception.bag import mcapfile
    writer = BagWriter(tmp_path / 'bag', chunk_size=4096)
    for i in range(300):
        writer.write_msg('/odom', odom(i), T0 + i)
    written = writer.bytes_written
    real_write = os.write

    def half_then_full(fd, view):
        if len(view) > 100:
            real_write(fd, view[:len(view) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, view)
    monkeypatch.setattr(mcapfile.os, 'write', half_then_full)
    with pytest.raises(OSError):
        for i in range(300, 600):
            writer.write_msg('/odom', odom(i), T0 + i)
    monkeypatch.undo()
    writer.abort()
    path = tmp_path / 'bag' / 'bag_0.mcap'
    assert path.stat().st_size == written + 50 and is_sealed(path)
    xs = [x for _, x, _ in decoded(path)]
    assert xs == [float(i) for i in range(len(xs))] and len(xs) >= 250


def test_full_tmpfs_writer_seals_and_repair_works_on_the_full_disk(tmpfs):
    """As a recorder does: a space reserve, given back when the disk is full."""
    from diffbot_interception.bag.space import SpaceReserve, free_bytes
    mnt = tmpfs('1m')
    bag = mnt / 'bag'
    bag.mkdir()
    reserve = SpaceReserve(bag)
    writer = BagWriter(bag, compression='none', chunk_size=8192)
    with pytest.raises(OSError) as info:
        for i in range(100_000):
            writer.write_msg('/odom', odom(i), T0 + i * 1000)
    assert info.value.errno == errno.ENOSPC
    reserve.release()
    writer.abort()
    path = bag / 'bag_0.mcap'
    assert is_sealed(path)
    assert free_bytes(mnt) < path.stat().st_size  # no room for a rewritten copy
    report = repair.repair_bag(str(bag))
    assert report.files[0].mode == 'sealed'
    xs = [x for _, x, _ in decoded(path)]
    assert len(xs) > 1000 and xs == [float(i) for i in range(len(xs))]
    assert metadata(bag)['message_count'] == len(xs) == report.messages


def test_a_file_that_cannot_get_its_header_is_not_left_behind(tmp_path, monkeypatch):
    """A split on a full disk: the next file cannot even take its header."""
    from diffbot_interception.bag import mcapfile
    writer = BagWriter(tmp_path / 'bag', chunk_size=4096, max_file_size=20_000,
                       compression='none')
    real_write = os.write

    def full_once_split(fd, view):
        if os.lseek(fd, 0, os.SEEK_CUR) == 0:  # the header of a new file
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, view)
    monkeypatch.setattr(mcapfile.os, 'write', full_once_split)
    with pytest.raises(OSError):
        for i in range(1000):
            writer.write_msg('/odom', odom(i), T0 + i)
    monkeypatch.undo()
    writer.abort()
    assert sorted(os.listdir(tmp_path / 'bag')) == ['bag_0.mcap']
    assert reader.has_summary(str(tmp_path / 'bag' / 'bag_0.mcap'))  # finished before
    report = repair.repair_bag(str(tmp_path / 'bag'))
    assert report.was_complete and report.messages == len(decoded(tmp_path / 'bag' / 'bag_0.mcap'))

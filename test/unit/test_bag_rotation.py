"""Rotation of a split bag (recorder.max_files): the newest files kept, the oldest deleted
first, metadata and size counting what is kept; read back with mcap_ros2."""
import os

import pytest
from test_bag_split import T0, decoded, metadata, odom

from diffbot_interception.bag import reader
from diffbot_interception.bag.writer import BagWriter


def write(bag, **kwargs):
    """1000 Odometry 1 ms apart, files of 0.25 s; returns the writer's size before closing."""
    with BagWriter(bag, chunk_size=4096, max_file_duration=0.25, **kwargs) as writer:
        for i in range(1000):
            writer.write_msg('/odom', odom(i), T0 + i * 1_000_000)
        return writer.size, writer.deleted_files


def test_rotation_keeps_the_newest_files(tmp_path):
    bag, full = tmp_path / 'bag', tmp_path / 'full'
    kept_size, deleted = write(bag, max_files=2)   # four files, the newest two kept
    full_size, _ = write(full)
    assert deleted == ['bag_0.mcap', 'bag_1.mcap']
    # the size that max_total_size caps counts the kept files only (the files' rosbag2
    # metadata records, which list the bag's files so far, differ by a few bytes)
    gone = sum(os.path.getsize(full / n) for n in deleted)
    assert gone > 40_000 and abs((full_size - kept_size) - gone) < 500
    assert sorted(os.listdir(bag)) == ['bag_2.mcap', 'bag_3.mcap', 'metadata.yaml']
    info = metadata(bag)
    assert info['relative_file_paths'] == ['bag_2.mcap', 'bag_3.mcap']
    xs = [x for name in info['relative_file_paths'] for _, x, _ in decoded(bag / name)]
    assert xs == [float(i) for i in range(502, 1000)]   # the newest, nothing twice
    assert info['message_count'] == len(xs) == sum(f['message_count'] for f in info['files'])
    assert info['topics_with_message_count'][0]['message_count'] == len(xs)
    # our reader finds the kept files, in order
    assert [os.path.basename(f) for f in reader.mcap_files(bag)] == ['bag_2.mcap', 'bag_3.mcap']
    assert sum(1 for _ in reader.iter_raw(bag)) == len(xs)


def test_max_files_zero_keeps_everything(tmp_path):
    bag = tmp_path / 'bag'
    assert write(bag)[1] == []
    assert len(metadata(bag)['relative_file_paths']) == 4


def test_negative_max_files_is_refused(tmp_path):
    with pytest.raises(ValueError, match='max_files'):
        BagWriter(tmp_path / 'bag', max_files=-1)

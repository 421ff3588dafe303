"""A nav_msgs/Path's waypoints from its CDR bytes (wire.path_cdr) against rclpy's own."""
import math
import random

import numpy as np
import pytest

pytest.importorskip('rclpy')

from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from diffbot_interception.wire.path_cdr import decode, path_view  # noqa: E402


def path(n, frames, seed=0):
    rng = random.Random(seed)
    msg = Path()
    msg.header.frame_id = frames[0]
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1234, 567
    for k in range(n):
        p = PoseStamped()
        p.header.frame_id = frames[(k % (len(frames) - 1)) + 1] if len(frames) > 1 else frames[0]
        p.header.stamp.sec = k
        p.pose.position.x, p.pose.position.y = rng.uniform(-50, 50), rng.uniform(-50, 50)
        p.pose.position.z = rng.uniform(-1, 1)
        yaw = rng.uniform(-math.pi, math.pi)
        p.pose.orientation.z, p.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        msg.poses.append(p)
    return msg


@pytest.mark.parametrize('n, frames', [
    (0, ['odom']), (1, ['odom']), (2, ['odom']), (500, ['odom']), (500, ['map']),
    (300, ['odom', '']), (300, ['odom', 'odom', 'map', 'odom']), (64, ['', 'a', 'abcdefg', 'xy']),
    (100, ['a_frame_of_nine_', 'a_frame_of_nine_'])])
def test_the_view_equals_rclpys_message(n, frames):
    msg = path(n, frames, seed=n)
    view = path_view(serialize_message(msg))
    assert view.frame_id == msg.header.frame_id and view.stamp_ns == 1234 * 10**9 + 567
    want = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses]).reshape(-1, 2)
    assert np.array_equal(view.points, want)
    assert view.pose_frames == {p.header.frame_id for p in msg.poses}


def test_same_length_other_frames_are_seen():
    """Equal-length frame ids that differ ('odom', 'base') take the pose-by-pose path."""
    view = path_view(serialize_message(path(40, ['odom', 'odom', 'base'])))
    assert view.pose_frames == {'odom', 'base'}


def test_not_plain_cdr_goes_to_rclpy():
    data = serialize_message(path(3, ['odom']))
    assert path_view(b'\x00\x07' + data[2:]) is None
    assert decode(data).points.shape == (3, 2)


@pytest.mark.parametrize('n, frame', [(0, 'odom'), (1, 'odom'), (7, 'odom'), (300, 'odom'),
                                      (50, ''), (50, 'odo'), (50, 'a_longer_frame_name')])
def test_the_bytes_equal_rclpys_serialization(n, frame):
    from diffbot_interception.wire.messages import fill_path
    from diffbot_interception.wire.path_cdr import path_bytes
    rng = np.random.default_rng(n)
    t_ns = np.sort(rng.integers(-5 * 10**9, 10**12, n))
    xy, theta = rng.uniform(-30, 30, (n, 2)), rng.uniform(-4, 4, n)
    msg = Path()
    fill_path(msg, t_ns.tolist(), xy, theta, frame, 987654321012)
    ours, theirs = path_bytes(t_ns, xy, theta, frame, 987654321012), serialize_message(msg)
    assert len(ours) == len(theirs)   # the padding differs: Fast CDR does not zero it
    back = deserialize_message(ours, Path)
    assert back.header == msg.header and len(back.poses) == n
    assert all(a == b for a, b in zip(back.poses, msg.poses))

"""The raw-CDR views of the nodes' inputs equal rclpy's own deserialization."""
import math
import random
import struct

import pytest
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from diffbot_interception.wire.cdr import DECODERS, decoder, type_name
from diffbot_interception.wire.messages import pose_twist, posture, stamp_ns, twist_of


def _floats(rng, n):
    pick = (lambda: rng.uniform(-1e3, 1e3), lambda: rng.choice([0.0, -0.0, math.inf, 1e-300]),
            lambda: rng.uniform(-1, 1) * 10 ** rng.randint(-300, 300))
    return [rng.choice(pick)() for _ in range(n)]


def _header(rng, h):
    h.stamp.sec, h.stamp.nanosec = rng.randint(-2**31, 2**31 - 1), rng.randint(0, 10**9 - 1)
    h.frame_id = ''.join(rng.choice('ab_/1') for _ in range(rng.randint(0, 13)))


def _random(rng, msg_type):
    msg = msg_type()
    if hasattr(msg, 'header'):
        _header(rng, msg.header)
    if msg_type is Odometry:
        msg.child_frame_id = 'x' * rng.randint(0, 9)
        p, t = msg.pose.pose, msg.twist.twist
        (p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y,
         p.orientation.z, p.orientation.w) = _floats(rng, 7)
        msg.pose.covariance[:] = _floats(rng, 36)
        t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = _floats(rng, 6)
    elif msg_type is PoseStamped:
        p = msg.pose
        (p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y,
         p.orientation.z, p.orientation.w) = _floats(rng, 7)
    elif msg_type in (Twist, TwistStamped):
        t = msg.twist if msg_type is TwistStamped else msg
        t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = _floats(rng, 6)
    elif msg_type is Clock:
        msg.clock.sec, msg.clock.nanosec = rng.randint(0, 2**31 - 1), rng.randint(0, 10**9 - 1)
    return msg


def _same(a, b):
    return a == b or (math.isnan(a) and math.isnan(b))


FIELDS = {
    Odometry: lambda m: (stamp_ns(m.header.stamp), m.header.frame_id, m.child_frame_id,
                         *pose_twist(m), m.pose.pose.position.z, m.twist.twist.linear.y),
    PoseStamped: lambda m: (stamp_ns(m.header.stamp), m.header.frame_id, *posture(m),
                            m.pose.orientation.w, m.pose.position.z),
    TwistStamped: lambda m: (stamp_ns(m.header.stamp), m.header.frame_id, *twist_of(m),
                             m.twist.angular.x),
    Twist: lambda m: (*twist_of(m), m.linear.z),
    Clock: lambda m: (stamp_ns(m.clock),),
}


@pytest.mark.parametrize('msg_type', list(FIELDS), ids=lambda t: t.__name__)
def test_views_equal_rclpy_deserialization(msg_type):
    rng = random.Random(7)
    decode = decoder(msg_type)
    for _ in range(300):
        data = serialize_message(_random(rng, msg_type))
        ours, theirs = FIELDS[msg_type](decode(data)), FIELDS[msg_type](deserialize_message(data, msg_type))
        assert all(_same(a, b) for a, b in zip(ours, theirs)), (ours, theirs)


def test_every_decoder_is_checked_and_big_endian_is_read():
    assert {type_name(t) for t in FIELDS} | {'sensor_msgs/msg/JointState'} == set(DECODERS)
    be = b'\x00\x00\x00\x00' + struct.pack('>iI', 5, 9)
    assert stamp_ns(decoder(Clock)(be).clock) == 5_000_000_009


def test_an_unsupported_type_is_refused_by_name():
    from sensor_msgs.msg import Imu
    with pytest.raises(KeyError, match='Imu'):
        decoder(Imu)


def test_joint_state_view_equals_rclpy():
    from sensor_msgs.msg import JointState
    rng = random.Random(5)
    for _ in range(200):
        n = rng.randint(0, 4)
        msg = JointState(name=['w' * rng.randint(0, 7) for _ in range(n)],
                         position=_floats(rng, n), velocity=_floats(rng, rng.randint(0, 3)),
                         effort=_floats(rng, n))
        _header(rng, msg.header)
        data = serialize_message(msg)
        ours, theirs = decoder(JointState)(data), deserialize_message(data, JointState)
        assert stamp_ns(ours.header.stamp) == stamp_ns(theirs.header.stamp)
        assert ours.name == list(theirs.name) and ours.header.frame_id == theirs.header.frame_id
        for field in ('position', 'velocity', 'effort'):
            assert all(_same(a, b) for a, b in zip(getattr(ours, field), getattr(theirs, field)))
            assert len(getattr(ours, field)) == len(getattr(theirs, field))


def _encoded_cases():
    from sensor_msgs.msg import JointState

    from diffbot_interception.wire import cdr
    from diffbot_interception.wire.messages import fill_pose_twist, quaternion_from_yaw, set_stamp, set_time
    rng = random.Random(3)
    for _ in range(100):
        t_ns = rng.randint(0, 2**31 * 10**9 - 1)
        frame = 'f' * rng.randint(0, 11)
        x, y, th, v, w = (f if math.isfinite(f) else 1e308 for f in _floats(rng, 5))
        m = Odometry()
        set_stamp(m.header, t_ns, frame)
        m.child_frame_id = frame + 'c'
        fill_pose_twist(m, x, y, th, v, w)
        yield m, cdr.odometry(t_ns, frame, frame + 'c', x, y, th, v, w)
        p = PoseStamped()
        set_stamp(p.header, t_ns, frame)
        p.pose.position.x, p.pose.position.y = x, y
        quaternion_from_yaw(th, p.pose.orientation)
        yield p, cdr.pose_stamped(t_ns, frame, x, y, th)
        s = TwistStamped()
        set_stamp(s.header, t_ns, frame)
        s.twist.linear.x, s.twist.angular.z = v, w
        yield s, cdr.twist(v, w, t_ns, frame)
        t = Twist()
        t.linear.x, t.angular.z = v, w
        yield t, cdr.twist(v, w)
        c = Clock()
        set_time(c.clock, t_ns)
        yield c, cdr.clock(t_ns)
        n = rng.randint(0, 3)
        j = JointState(name=[f'j{i}' * (i + 1) for i in range(n)], position=_floats(rng, n),
                       velocity=_floats(rng, n), effort=_floats(rng, n))
        set_stamp(j.header, t_ns, frame)
        yield j, cdr.joint_state(t_ns, frame, j.name, j.position, j.velocity, j.effort)


def test_encoders_write_what_rclpy_serializes():
    """rclpy reads our bytes back as the message (padding and the trailing bytes rclpy
    leaves after the data are not specified by CDR, so bytes are not compared)."""
    for msg, ours in _encoded_cases():
        back = deserialize_message(ours, type(msg))
        assert back == msg, type(msg).__name__

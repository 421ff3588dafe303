"""Fast CDR of the graph's messages: views of received bytes, bytes of sent messages.

rclpy turns each received message into nested Python message objects (an Odometry:
about 50 us, two 36-element covariance arrays included), which is most of a lockstep
step's cost.  The nodes read a handful of fields, so their subscriptions take the raw
CDR bytes and these functions unpack just those fields into small read-only views
with the attribute paths of the ROS messages (``msg.header.stamp.sec``,
``msg.pose.pose.position.x``, ``msg.twist.twist.angular.z``...), so the nodes'
callbacks and :mod:`.messages` read them as they read rclpy's messages.

Plain CDR (XCDR1, little or big endian, as rmw_fastrtps writes ROS messages) is decoded
here; any other encapsulation falls back to rclpy's own deserialization.  Likewise the
nodes publish the bytes that the encoders below write (rclpy's publish takes bytes), a
few microseconds instead of building and converting message objects.  The test suite
checks every view against rclpy's deserialization of random messages, and every
encoder byte for byte against rclpy's serialization.
"""
from __future__ import annotations

import struct
from types import SimpleNamespace as View

from diffbot_interception.core.timebase import NS_PER_S
from diffbot_interception.wire.messages import quaternion_of_yaw

_ENDIAN = {b'\x00\x01': '<', b'\x00\x00': '>'}  # CDR_LE, CDR_BE encapsulation ids


class _Reader:
    """Sequential CDR reader; offsets count from the end of the 4-byte encapsulation."""

    __slots__ = ('data', 'pos', 'end')

    def __init__(self, data: bytes, end: str):
        self.data, self.pos, self.end = data, 4, end

    def align(self, n: int) -> None:
        self.pos += -(self.pos - 4) % n

    def unpack(self, fmt: str, size: int, align: int):
        self.align(align)
        out = struct.unpack_from(self.end + fmt, self.data, self.pos)
        self.pos += size
        return out

    def string(self) -> str:
        (n,) = self.unpack('I', 4, 4)
        text = self.data[self.pos:self.pos + n - 1].decode()
        self.pos += n
        return text

    def header(self) -> View:
        sec, nanosec = self.unpack('iI', 8, 4)
        return View(stamp=View(sec=sec, nanosec=nanosec), frame_id=self.string())


def _vec(x, y, z) -> View:
    return View(x=x, y=y, z=z)


def _pose(r: _Reader) -> View:
    px, py, pz, qx, qy, qz, qw = r.unpack('7d', 56, 8)
    return View(position=_vec(px, py, pz), orientation=View(x=qx, y=qy, z=qz, w=qw))


def _twist(r: _Reader) -> View:
    lx, ly, lz, ax, ay, az = r.unpack('6d', 48, 8)
    return View(linear=_vec(lx, ly, lz), angular=_vec(ax, ay, az))


def _odometry(r: _Reader) -> View:
    header, child = r.header(), r.string()
    pose = _pose(r)
    r.pos += 36 * 8  # covariance (aligned already: 7 doubles)
    twist = _twist(r)
    return View(header=header, child_frame_id=child, pose=View(pose=pose), twist=View(twist=twist))


def _pose_stamped(r: _Reader) -> View:
    header = r.header()
    return View(header=header, pose=_pose(r))


def _twist_stamped(r: _Reader) -> View:
    header = r.header()
    return View(header=header, twist=_twist(r))


def _clock(r: _Reader) -> View:
    sec, nanosec = r.unpack('iI', 8, 4)
    return View(clock=View(sec=sec, nanosec=nanosec))


def _joint_state(r: _Reader) -> View:
    header = r.header()
    (n,) = r.unpack('I', 4, 4)
    names = [r.string() for _ in range(n)]
    arrays = []
    for _ in range(3):
        (k,) = r.unpack('I', 4, 4)
        arrays.append(list(r.unpack(f'{k}d', 8 * k, 8)) if k else [])
    return View(header=header, name=names, position=arrays[0], velocity=arrays[1],
                effort=arrays[2])


#: ROS type name -> decoder of a reader positioned after the encapsulation
DECODERS = {'nav_msgs/msg/Odometry': _odometry, 'geometry_msgs/msg/PoseStamped': _pose_stamped,
            'geometry_msgs/msg/TwistStamped': _twist_stamped,
            'geometry_msgs/msg/Twist': _twist, 'rosgraph_msgs/msg/Clock': _clock,
            'sensor_msgs/msg/JointState': _joint_state}


def type_name(msg_type) -> str:
    """'pkg/msg/Name' of a generated message class."""
    pkg = msg_type.__module__.split('.')[0]
    return f'{pkg}/msg/{msg_type.__name__}'


def decoder(msg_type):
    """``decode(data: bytes)`` -> view of a ``msg_type`` message; KeyError if not supported."""
    fast = DECODERS[type_name(msg_type)]

    def decode(data: bytes):
        end = _ENDIAN.get(bytes(data[:2]))
        if end is None:  # another encapsulation (XCDR2...): rclpy knows them all
            from rclpy.serialization import deserialize_message
            return deserialize_message(data, msg_type)
        return fast(_Reader(data, end))
    return decode


# ----------------------------------------------------------------------------- encoding

_ZEROS36 = bytes(36 * 8)


class _Writer:
    """Sequential little-endian CDR writer (what rclpy's serialization writes)."""

    __slots__ = ('parts', 'pos')

    def __init__(self):
        self.parts, self.pos = [b'\x00\x01\x00\x00'], 0

    def pack(self, fmt: str, align: int, *values) -> None:
        pad = -self.pos % align
        data = (b'\x00' * pad) + struct.pack('<' + fmt, *values)
        self.parts.append(data)
        self.pos += len(data)

    def raw(self, data: bytes) -> None:
        self.parts.append(data)
        self.pos += len(data)

    def string(self, text: str) -> None:
        data = text.encode() + b'\x00'
        self.pack('I', 4, len(data))
        self.raw(data)

    def header(self, t_ns: int, frame_id: str) -> None:
        sec, nanosec = divmod(int(t_ns), NS_PER_S)
        self.pack('iI', 4, sec, nanosec)
        self.string(frame_id)

    def bytes(self) -> bytes:
        return b''.join(self.parts)


def odometry(t_ns: int, frame_id: str, child_frame_id: str, x: float, y: float, theta: float,
             v: float, w: float) -> bytes:
    """CDR of a nav_msgs/Odometry: planar pose (x, y [m], theta [rad]), twist (v [m/s],
    w [rad/s]), zero covariances (as :func:`..messages.fill_pose_twist` writes it)."""
    out = _Writer()
    out.header(t_ns, frame_id)
    out.string(child_frame_id)
    out.pack('7d', 8, float(x), float(y), 0.0, *quaternion_of_yaw(float(theta)))
    out.raw(_ZEROS36)
    out.pack('6d', 8, float(v), 0.0, 0.0, 0.0, 0.0, float(w))
    out.raw(_ZEROS36)
    return out.bytes()


def pose_stamped(t_ns: int, frame_id: str, x: float, y: float, yaw: float) -> bytes:
    """CDR of a geometry_msgs/PoseStamped: position (x, y [m]) and heading ``yaw`` [rad]."""
    out = _Writer()
    out.header(t_ns, frame_id)
    out.pack('7d', 8, float(x), float(y), 0.0, *quaternion_of_yaw(float(yaw)))
    return out.bytes()


def twist(v: float, w: float, t_ns: int | None = None, frame_id: str = '') -> bytes:
    """CDR of a geometry_msgs/TwistStamped (``t_ns`` given) or Twist: v [m/s], w [rad/s]."""
    out = _Writer()
    if t_ns is not None:
        out.header(t_ns, frame_id)
    out.pack('6d', 8, float(v), 0.0, 0.0, 0.0, 0.0, float(w))
    return out.bytes()


def clock(t_ns: int) -> bytes:
    """CDR of a rosgraph_msgs/Clock at ``t_ns`` [ns]."""
    out = _Writer()
    out.pack('iI', 4, *divmod(int(t_ns), NS_PER_S))
    return out.bytes()


def joint_state(t_ns: int, frame_id: str, names, position, velocity, effort) -> bytes:
    """CDR of a sensor_msgs/JointState (names, and position/velocity/effort per joint)."""
    out = _Writer()
    out.header(t_ns, frame_id)
    out.pack('I', 4, len(names))
    for name in names:
        out.string(name)
    for values in (position, velocity, effort):
        out.pack('I', 4, len(values))
        if values:  # an empty sequence has no alignment padding
            out.pack(f'{len(values)}d', 8, *map(float, values))
    return out.bytes()

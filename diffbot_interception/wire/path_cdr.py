"""nav_msgs/Path to and from CDR bytes with numpy, without rclpy's message objects.

rclpy turns a received nav_msgs/Path into one Python object per pose, header, stamp, point
and quaternion: a 100,000-pose plan takes seconds (issue 21 item 7), on the executor that
also runs the control loop in the composed graph.  The reference node needs the header
and the poses' x, y: :func:`path_view` reads them from the raw bytes, the poses with numpy
strides when every pose's frame_id has the same length (what planners send), else pose by
pose.  Plain CDR (XCDR1, either endianness) as rmw_fastrtps writes it; anything else goes to
rclpy's deserialization (:func:`decode`).  :func:`path_bytes` writes the reference node's
``/reference_path`` (up to 20,000 poses) the same way: building rclpy's objects for it held
the GIL so long that the node's timer, on another thread, was late by 100 ms and more.

Layout (offsets from the end of the 4-byte encapsulation, each field at its own alignment):
header (int32 sec, uint32 nanosec, string frame_id: uint32 length with the NUL, bytes),
uint32 count, then per pose a header and 7 float64 (position x, y, z; orientation x, y, z, w).
"""
from __future__ import annotations

import math
from types import SimpleNamespace as View

import numpy as np

from diffbot_interception.core.timebase import NS_PER_S
from diffbot_interception.wire.cdr import _ENDIAN, _Reader, _Writer

_POSE_TAIL = 56  #: [bytes] position and orientation: 7 float64


def _pose(r: _Reader):
    """One PoseStamped at the reader: (frame_id bytes, x, y); the reader ends after it."""
    r.unpack('iI', 8, 4)
    (n,) = r.unpack('I', 4, 4)
    frame = bytes(r.data[r.pos:r.pos + n - 1])
    r.pos += n
    r.align(8)
    x, y = r.unpack('dd', 16, 8)
    r.pos += _POSE_TAIL - 16
    return frame, x, y


def _strided(data, end: str, start: int, count: int, first_frame: bytes):
    """x, y (count, 2) of ``count`` poses from ``start`` (8-aligned) if all of them have a
    frame_id of ``first_frame``'s length and bytes, else None."""
    n_str = len(first_frame) + 1
    head = (12 + n_str + 7) // 8 * 8   # stamp, length, characters, padded to the point
    stride = head + _POSE_TAIL
    if count == 0:
        return np.empty((0, 2))
    if len(data) < start + stride * count:
        return None
    lengths = np.ndarray((count,), dtype=end + 'u4', buffer=data, offset=start + 8, strides=(stride,))
    if not (lengths == n_str).all():
        return None
    if first_frame:
        chars = np.ndarray((count, n_str - 1), dtype=np.uint8, buffer=data, offset=start + 12,
                           strides=(stride, 1))
        if not (chars == np.frombuffer(first_frame, dtype=np.uint8)).all():
            return None
    return np.ndarray((count, 2), dtype=end + 'f8', buffer=data, offset=start + head,
                      strides=(stride, 8)).astype(np.float64)


def path_view(data: bytes):
    """``View(stamp_ns, frame_id, points (n, 2), pose_frames (set of str))`` of a serialized
    nav_msgs/Path, or None if it is not plain CDR (then use rclpy)."""
    end = _ENDIAN.get(bytes(data[:2]))
    if end is None:
        return None
    r = _Reader(data, end)
    h = r.header()
    (n,) = r.unpack('I', 4, 4)
    points, frames = np.empty((n, 2)), set()
    if n:
        frame, points[0, 0], points[0, 1] = _pose(r)
        frames.add(frame.decode())
        rest = _strided(data, end, r.pos, n - 1, frame)
        if rest is not None:
            points[1:] = rest
        else:   # frames of different lengths: pose by pose
            for k in range(1, n):
                frame, points[k, 0], points[k, 1] = _pose(r)
                frames.add(frame.decode())
    return View(stamp_ns=h.stamp.sec * NS_PER_S + h.stamp.nanosec, frame_id=h.frame_id,
                points=points, pose_frames=frames)


def decode(data: bytes):
    """:func:`path_view` of ``data``, or of rclpy's deserialization when not plain CDR."""
    view = path_view(data)
    if view is not None:
        return view
    from nav_msgs.msg import Path
    from rclpy.serialization import deserialize_message

    from diffbot_interception.wire.messages import path_points, stamp_ns
    msg = deserialize_message(data, Path)
    return View(stamp_ns=stamp_ns(msg.header.stamp), frame_id=msg.header.frame_id,
                points=path_points(msg), pose_frames={p.header.frame_id for p in msg.poses})


def path_bytes(t_ns, xy, theta, frame_id: str, stamp_ns: int) -> bytes:
    """CDR of the nav_msgs/Path that :func:`..messages.fill_path` fills (what rclpy's
    serialization of it writes, but zeros where Fast CDR leaves its padding as it was),
    written with numpy: poses stamped ``t_ns`` [ns], at ``xy``
    [m] heading ``theta`` [rad], all in ``frame_id``; the header stamped ``stamp_ns``."""
    t_ns = np.asarray(t_ns, dtype=np.int64).reshape(-1)
    xy, theta = np.asarray(xy, dtype=np.float64).reshape(-1, 2), np.asarray(theta, dtype=np.float64)
    out, n = _Writer(), len(t_ns)
    out.header(stamp_ns, frame_id)
    out.pack('I', 4, n)
    if n:
        out.header(int(t_ns[0]), frame_id)   # the first pose: its padding depends on what came before
        out.pack('7d', 8, xy[0, 0], xy[0, 1], 0.0, 0.0, 0.0, math.sin(0.5 * theta[0]),
                 math.cos(0.5 * theta[0]))
        out.raw(_poses(t_ns[1:], xy[1:], theta[1:], frame_id.encode()))
    return out.bytes()


def _poses(t_ns, xy, theta, frame: bytes) -> bytes:
    """PoseStamped after PoseStamped, each from an 8-aligned offset (module docstring)."""
    n_str = len(frame) + 1
    head = (12 + n_str + 7) // 8 * 8
    stride, n = head + _POSE_TAIL, len(t_ns)
    if n == 0:
        return b''
    buf = np.zeros(n * stride, dtype=np.uint8)
    sec, nanosec = np.divmod(t_ns, NS_PER_S)
    np.ndarray((n,), '<i4', buf, 0, (stride,))[:] = sec
    np.ndarray((n,), '<u4', buf, 4, (stride,))[:] = nanosec
    np.ndarray((n,), '<u4', buf, 8, (stride,))[:] = n_str
    if frame:
        np.ndarray((n, n_str - 1), np.uint8, buf, 12, (stride, 1))[:] = np.frombuffer(frame, np.uint8)
    tail = np.ndarray((n, 7), '<f8', buf, head, (stride, 8))
    tail[:, :2] = xy
    tail[:, 5], tail[:, 6] = np.sin(0.5 * theta), np.cos(0.5 * theta)
    return buf.tobytes()

"""Conversions between ROS messages and the core's numbers: stamps, headings, poses, twists.

The one place where a stamp becomes nanoseconds, a yaw becomes a quaternion (and back),
and an Odometry or Twist(Stamped) becomes the tuples the core takes.  Nodes, tools and
benchmarks import these; nothing here creates a node or needs an rclpy context.
"""
from __future__ import annotations

import math

from diffbot_interception.core.timebase import NS_PER_S


def stamp_ns(stamp) -> int:
    """builtin_interfaces/Time to integer nanoseconds [ns]."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def set_time(stamp, t_ns: int) -> None:
    """Write integer nanoseconds [ns] into a builtin_interfaces/Time."""
    stamp.sec, stamp.nanosec = divmod(int(t_ns), NS_PER_S)


def set_stamp(header, t_ns: int, frame_id: str) -> None:
    """Fill a std_msgs/Header: stamp from nanoseconds [ns] and the frame id."""
    set_time(header.stamp, t_ns)
    header.frame_id = frame_id


def quaternion_of_yaw(yaw: float) -> tuple:
    """(x, y, z, w) of the rotation about z by ``yaw`` [rad]."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def quaternion_from_yaw(yaw: float, q) -> None:
    """Write the rotation about z by ``yaw`` [rad] into a geometry_msgs/Quaternion."""
    q.x, q.y, q.z, q.w = quaternion_of_yaw(yaw)


def yaw_from_quaternion(q) -> float:
    """Heading [rad] in (-pi, pi] of a geometry_msgs/Quaternion (rotation about z)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def pose_twist(msg) -> tuple:
    """nav_msgs/Odometry to (x [m], y [m], theta [rad], v [m/s], w [rad/s])."""
    p, t = msg.pose.pose, msg.twist.twist
    return (p.position.x, p.position.y, yaw_from_quaternion(p.orientation), t.linear.x, t.angular.z)


def fill_pose_twist(msg, x: float, y: float, theta: float, v: float, w: float) -> None:
    """Write a planar pose and twist into a nav_msgs/Odometry (the inverse of :func:`pose_twist`)."""
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
    quaternion_from_yaw(float(theta), msg.pose.pose.orientation)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(v), float(w)


def posture(msg) -> tuple:
    """geometry_msgs/PoseStamped of a tracking error to (x_e [m], y_e [m], theta_e [rad])."""
    p = msg.pose
    return p.position.x, p.position.y, yaw_from_quaternion(p.orientation)


def twist_of(msg) -> tuple:
    """(v [m/s], w [rad/s]) of a geometry_msgs/Twist or TwistStamped."""
    twist = msg.twist if hasattr(msg, 'header') else msg
    return twist.linear.x, twist.angular.z


#: label of the /reference_plan message layout: [epoch_sec, epoch_nanosec, tp...]
PLAN_LABEL = 'diffbot_interception/reference_plan:v1 [epoch_sec, epoch_nanosec, tp...]'


def fill_plan(msg, tp, epoch_ns: int) -> None:
    """Write a packed trajectory ``tp`` (core.trajectories) and the stamp [ns] of its t = 0
    into a std_msgs/Float64MultiArray: what the reference node follows, for the nodes that
    need its future (trajectory prediction, HPTC's time, the plant's goal check)."""
    from std_msgs.msg import MultiArrayDimension
    sec, nsec = divmod(int(epoch_ns), NS_PER_S)
    data = [float(sec), float(nsec)] + [float(v) for v in tp]
    msg.layout.dim = [MultiArrayDimension(label=PLAN_LABEL, size=len(data), stride=len(data))]
    msg.layout.data_offset = 0
    msg.data = data


def plan_bytes(tp, epoch_ns: int) -> bytes:
    """CDR of the /reference_plan that :func:`fill_plan` fills (what rclpy's serialization of
    it writes), with numpy: a navigator's 100,000-pose plan is 1.1 M doubles, and building
    rclpy's message and serializing it held the GIL 100 ms and more, on whichever thread,
    so the control chain beside it (the composed graph, or the reference node's own timer)
    was late by as much.  Layout: MultiArrayLayout (uint32 1 dimension: string label,
    uint32 size, uint32 stride; uint32 data_offset), then uint32 count and the float64s
    from an 8-aligned offset."""
    import numpy as np

    from diffbot_interception.wire.cdr import _Writer
    sec, nsec = divmod(int(epoch_ns), NS_PER_S)
    tp = np.asarray(tp, dtype='<f8').reshape(-1)
    n = tp.size + 2
    out = _Writer()
    out.pack('I', 4, 1)
    out.string(PLAN_LABEL)
    out.pack('III', 4, n, n, 0)
    out.pack('I', 4, n)
    out.pack('2d', 8, float(sec), float(nsec))
    out.raw(tp.tobytes())
    return out.bytes()


def plan_of(msg):
    """(tp (k,) float64 ndarray, epoch [ns]) of a /reference_plan message; None if its
    layout is not ours (another publisher's Float64MultiArray)."""
    import numpy as np
    dims = msg.layout.dim
    if len(dims) != 1 or dims[0].label != PLAN_LABEL or len(msg.data) < 3:
        return None
    data = np.asarray(msg.data, dtype=np.float64)
    if not np.isfinite(data).all():
        return None
    return data[2:].copy(), int(data[0]) * NS_PER_S + int(data[1])


def plan_of_cdr(data: bytes):
    """:func:`plan_of` of a /reference_plan's CDR bytes (a raw subscription): the float64s
    are read in place with numpy instead of through rclpy's message, whose 1.1 M Python
    floats for a navigator's 100,000-pose plan held the GIL 5-8 ms in each node.  Either
    byte order; None if the layout is not ours or the bytes are short or not finite."""
    import struct

    import numpy as np
    if len(data) < 8 or data[1] not in (0, 1):
        return None
    end = '<' if data[1] == 1 else '>'
    try:
        pos = 4  # after the encapsulation header; CDR aligns from here
        (ndim,) = struct.unpack_from(end + 'I', data, pos)
        (n_label,) = struct.unpack_from(end + 'I', data, pos + 4)
        label, pos = data[pos + 8:pos + 8 + max(n_label - 1, 0)], pos + 8 + n_label
        pos += -(pos - 4) % 4
        (count,) = struct.unpack_from(end + 'I', data, pos + 12)  # after size, stride, offset
        pos += 16
        pos += -(pos - 4) % 8
    except struct.error:
        return None
    if ndim != 1 or label != PLAN_LABEL.encode() or count < 3 or len(data) < pos + 8 * count:
        return None
    values = np.frombuffer(data, dtype=end + 'f8', count=count, offset=pos)
    if not np.isfinite(values).all():
        return None
    return values[2:].astype(np.float64), int(values[0]) * NS_PER_S + int(values[1])


def path_points(msg):
    """The poses of a nav_msgs/Path as waypoints (n, 2) [m] (x, y; headings are not used:
    the reference's heading is the tangent of the curve through them)."""
    import numpy as np
    poses = msg.poses
    out = np.empty((len(poses), 2))
    for i, p in enumerate(poses):
        out[i, 0], out[i, 1] = p.pose.position.x, p.pose.position.y
    return out


def fill_path(msg, t_ns, xy, theta, frame_id: str, stamp_ns_: int) -> None:
    """Write poses (x, y) [m] with headings [rad] and stamps [ns] into a nav_msgs/Path whose
    header is stamped ``stamp_ns_`` in ``frame_id``."""
    from geometry_msgs.msg import PoseStamped
    set_stamp(msg.header, stamp_ns_, frame_id)
    for t, (x, y), th in zip(t_ns, xy, theta):
        pose = PoseStamped()
        set_stamp(pose.header, int(t), frame_id)
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        quaternion_from_yaw(float(th), pose.pose.orientation)
        msg.poses.append(pose)

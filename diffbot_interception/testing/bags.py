"""What the graph tests read back from a run's bag, through mcap_ros2 (an independent
reader: not our bag reader, so a bug there cannot hide one in our writer)."""
from __future__ import annotations

import math

import numpy as np
from mcap_ros2.reader import read_ros2_messages


def yaw(q) -> float:
    """Yaw [rad] of a geometry_msgs Quaternion."""
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def stamp_of(msg) -> int:
    """The header stamp of a stamped message [ns]."""
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def odom_states(bag, topic: str = '/odom') -> tuple[np.ndarray, np.ndarray]:
    """Stamps (n,) [ns] and states (n, 5) (x, y, theta, v, w) of ``bag``'s /odom (or another
    nav_msgs/Odometry ``topic``: /reference), the first message of each stamp."""
    rows = {}
    for m in read_ros2_messages(str(bag / 'bag_0.mcap'), topics=[topic]):
        msg = m.ros_msg
        p, tw = msg.pose.pose, msg.twist.twist
        rows.setdefault(stamp_of(msg), (p.position.x, p.position.y, yaw(p.orientation),
                                        tw.linear.x, tw.angular.z))
    stamps = np.array(sorted(rows))
    return stamps, np.array([rows[s] for s in stamps])


def stamped_commands(bag) -> dict:
    """``{stamp [ns]: (v, w)}`` of ``bag``'s /cmd_vel (TwistStamped), the first of each stamp."""
    rows = {}
    for m in read_ros2_messages(str(bag / 'bag_0.mcap'), topics=['/cmd_vel']):
        tw = m.ros_msg.twist
        rows.setdefault(stamp_of(m.ros_msg), (tw.linear.x, tw.angular.z))
    return rows


def lockstep_sample(t_ns: int, err, twist):
    """(tracking error, reference) messages of one lockstep sample at stamp ``t_ns`` [ns]:
    a PoseStamped of ``err`` = (x_e, y_e, theta_e) and an Odometry of ``twist`` = (v, w),
    as the error transform and the reference node send them to the controller."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry

    from diffbot_interception.wire.messages import quaternion_from_yaw, set_stamp
    e = PoseStamped()
    set_stamp(e.header, t_ns, 'base_link')
    e.pose.position.x, e.pose.position.y = err[:2]
    quaternion_from_yaw(err[2], e.pose.orientation)
    r = Odometry()
    set_stamp(r.header, t_ns, 'odom')
    r.twist.twist.linear.x, r.twist.twist.angular.z = twist
    return e, r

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


def state_deviation(got, want) -> np.ndarray:
    """|got - want| per step and component of two (n, 5) state arrays (x, y, theta, v, w),
    the heading's difference wrapped into [0, pi]."""
    got, want = np.asarray(got), np.asarray(want)
    diff = np.abs(got - want)
    diff[:, 2] = np.abs((got[:, 2] - want[:, 2] + np.pi) % (2 * np.pi) - np.pi)
    return diff


def assert_states_equal(got, want, what: str = 'max deviation', tol: float = 1e-9) -> None:
    """Every component of every step within ``tol`` (lockstep equals the simulator)."""
    diff = state_deviation(got, want)
    assert diff.max() < tol, f'{what} {diff.max():.3g} at step {diff.max(1).argmax()}'


def assert_every_step(stamps, dt: float, n: int) -> None:
    """The stamps [ns] are the control steps 0..n-1 of period ``dt`` [s], none missing."""
    steps = np.rint(np.asarray(stamps) / (dt * 1e9)).astype(int)
    assert list(steps) == list(range(n)), 'a control step is missing from the bag'


def assert_bag_odometry_is(bag, want, dt: float, what: str = 'max deviation') -> None:
    """``bag``'s /odom holds every control step and equals ``want`` (n, 5), the simulator's
    odometry or state: the check every "lockstep equals the simulator" test makes."""
    stamps, odom = odom_states(bag)
    assert_every_step(stamps, dt, len(want))
    assert_states_equal(odom, want, what)

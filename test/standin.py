"""A stand-in robot driver for graph tests: its own dynamics, not a copy of our plant.

A unicycle whose body velocities follow the command through a first-order lag of
``tau`` [s] under the driver's own speed and acceleration limits, integrated on the
wall clock and published as /odom at ``rate`` [Hz] (the way a ros2_control
diff_drive_controller or a simulator's plugin serves ``cmd_vel`` / ``odom``).  It runs
on a test :class:`rosgraph.Listener`'s node, spun by the test.
"""
from __future__ import annotations

import math
import time

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy

HOUR = 3600.0


def set_stamp(header, t: float) -> None:
    sec = int(t)
    header.stamp.sec, header.stamp.nanosec = sec, int(round((t - sec) * 1e9))


def _clip(x, bound):
    return max(-bound, min(bound, x))


class LagDriver:
    """The driver; ``cmds`` holds (wall time, v, w) of every command received.

    ``paused`` stops its odometry; ``future_once()`` sends one /odom stamped an hour
    ahead.  ``errors`` holds (wall time, x_e, y_e) from ``error_topic`` if given.
    """

    def __init__(self, node, cmd_topic='cmd_vel', odom_topic='odom', stamped=True,
                 pose=(0.0, 0.0, 0.0), tau=0.1, v_max=1.0, w_max=3.0, a_max=2.0,
                 alpha_max=8.0, rate=50.0, best_effort=False, error_topic=None):
        self.x, self.y, self.th = pose
        self.tau, self.limits = tau, (v_max, w_max, a_max, alpha_max)
        self.v = self.w = 0.0
        self.cmd, self.cmds, self.errors = (0.0, 0.0), [], []
        self.paused, self._future, self.last = False, False, time.monotonic()
        node.create_subscription(TwistStamped if stamped else Twist, cmd_topic, self._on_cmd, 100)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
                         else ReliabilityPolicy.RELIABLE)
        self.pub = node.create_publisher(Odometry, odom_topic, qos)
        if error_topic:
            node.create_subscription(PoseStamped, error_topic, lambda m: self.errors.append(
                (time.time(), m.pose.position.x, m.pose.position.y)), 100)
        node.create_timer(1.0 / rate, self._step)

    def _on_cmd(self, msg):
        twist = msg.twist if hasattr(msg, 'header') else msg
        self.cmd = (twist.linear.x, twist.angular.z)
        self.cmds.append((time.time(), *self.cmd))

    def future_once(self) -> None:
        self._future = True

    def _step(self):
        now = time.monotonic()
        dt, self.last = now - self.last, now
        v_max, w_max, a_max, alpha_max = self.limits
        a = min(1.0, dt / self.tau)
        dv = _clip(a * (_clip(self.cmd[0], v_max) - self.v), a_max * dt)
        dw = _clip(a * (_clip(self.cmd[1], w_max) - self.w), alpha_max * dt)
        self.v, self.w = self.v + dv, self.w + dw
        self.x += self.v * math.cos(self.th) * dt
        self.y += self.v * math.sin(self.th) * dt
        self.th += self.w * dt
        if self.paused:
            return
        m = Odometry()
        set_stamp(m.header, time.time() + (HOUR if self._future else 0.0))
        self._future = False
        m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
        m.pose.pose.position.x, m.pose.pose.position.y = self.x, self.y
        m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(self.th / 2), math.cos(self.th / 2)
        m.twist.twist.linear.x, m.twist.twist.angular.z = self.v, self.w
        self.pub.publish(m)

"""A stand-in robot driver for the identification tests: a process of its own over Fast DDS.

Not our plant, nor the core's model: per channel the command received at wall time t_rx
acts from t_rx + DELAY (a queue), is clipped to the velocity limit and drives a
zero-order-hold discrete first-order lag on a 1 ms grid, y+ = a y + (1 - a) r with
a = exp(-h / tau), whose change per step is clipped to the acceleration limit; a command
older than TIMEOUT counts as zero.  The pose integrates the unicycle on the same grid
(heading at mid-step).  A wall-clock timer at ODOM_RATE advances the grid to the present
and publishes /odom stamped with the time of the state, pose and twist with seeded
Gaussian noise.

    python standin_driver.py [--unstamped] [--seed N]      (ROS_DOMAIN_ID from the env)
"""
import argparse
import collections
import math
import sys

import numpy as np
import rclpy
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

H_NS = 1_000_000  # [ns] integration grid
ODOM_RATE = 100.0  # [Hz]
DELAY = 0.03  # [s] from receiving a command to acting on it
TIMEOUT = 0.5  # [s] a command older than this counts as zero
#: per channel: tau [s], velocity limit [m/s | rad/s] or None, acceleration limit or None
TRUTH = {'v': (0.05, 0.4, None), 'w': (0.08, None, 4.0)}
NOISE = {'v': 0.01, 'w': 0.02, 'xy': 0.002, 'theta': 0.005}  # [m/s, rad/s, m, rad] std


class Channel:
    """One velocity loop on the 1 ms grid."""

    def __init__(self, tau, u_max, a_max):
        self.a = math.exp(-H_NS * 1e-9 / tau)
        self.u_max, self.step_max = u_max, None if a_max is None else a_max * H_NS * 1e-9
        self.y = 0.0

    def step(self, u):
        r = u if self.u_max is None else min(max(u, -self.u_max), self.u_max)
        change = (1.0 - self.a) * (r - self.y)
        if self.step_max is not None:
            change = min(max(change, -self.step_max), self.step_max)
        self.y += change
        return self.y


class StandinDriver(Node):
    def __init__(self, stamped, seed):
        super().__init__('standin_driver')
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(TwistStamped if stamped else Twist, 'cmd_vel', self._on_cmd, qos)
        self.pub = self.create_publisher(Odometry, 'odom', qos)
        self.rng = np.random.default_rng(seed)
        self.queue = collections.deque()  # (t_act [ns], t_rx [ns], v, w)
        self.cmd = (0, 0.0, 0.0)  # (t_rx, v, w) in force
        self.v, self.w = Channel(*TRUTH['v']), Channel(*TRUTH['w'])
        self.pose = [0.0, 0.0, 0.0]
        self.t_ns = self.get_clock().now().nanoseconds
        self.create_timer(1.0 / ODOM_RATE, self._on_timer)

    def _on_cmd(self, msg):
        twist = msg.twist if hasattr(msg, 'header') else msg
        t_rx = self.get_clock().now().nanoseconds
        self.queue.append((t_rx + int(DELAY * 1e9), t_rx, twist.linear.x, twist.angular.z))

    def _advance(self, now_ns):
        h = H_NS * 1e-9
        while self.t_ns + H_NS <= now_ns:
            while self.queue and self.queue[0][0] <= self.t_ns:
                self.cmd = self.queue.popleft()[1:]
            fresh = self.t_ns - self.cmd[0] <= TIMEOUT * 1e9
            v0, w0 = self.v.y, self.w.y
            v = self.v.step(self.cmd[1] if fresh else 0.0)
            w = self.w.step(self.cmd[2] if fresh else 0.0)
            x, y, th = self.pose
            mid = th + 0.25 * (w0 + w) * h
            self.pose = [x + 0.5 * (v0 + v) * math.cos(mid) * h,
                         y + 0.5 * (v0 + v) * math.sin(mid) * h, th + 0.5 * (w0 + w) * h]
            self.t_ns += H_NS

    def _on_timer(self):
        self._advance(self.get_clock().now().nanoseconds)
        n = self.rng.standard_normal(5)
        msg = Odometry()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.t_ns, 10**9)
        msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
        x, y, th = self.pose
        p = msg.pose.pose
        p.position.x, p.position.y = x + NOISE['xy'] * n[0], y + NOISE['xy'] * n[1]
        yaw = th + NOISE['theta'] * n[2]
        p.orientation.z, p.orientation.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
        msg.twist.twist.linear.x = self.v.y + NOISE['v'] * n[3]
        msg.twist.twist.angular.z = self.w.y + NOISE['w'] * n[4]
        self.pub.publish(msg)


def main():
    p = argparse.ArgumentParser()
    p.add_argument('--unstamped', action='store_true', help='subscribe to Twist, not TwistStamped')
    p.add_argument('--seed', type=int, default=0)
    args = p.parse_args()
    rclpy.init()
    node = StandinDriver(not args.unstamped, args.seed)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())

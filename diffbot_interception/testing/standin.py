"""The stand-in robot driver of the graph tests: its own dynamics, not a copy of our plant.

Per channel (v, omega) the command in force drives a zero-order-hold discrete first-order
lag on a 1 ms grid, y+ = a y + (1 - a) r with a = exp(-h / tau), its reference r clipped to
the velocity limit and its change per step to the acceleration limit (:class:`Channel`); the
pose integrates the unicycle on the same grid, heading at mid-step (:class:`Robot`).  A
wall-clock timer advances the grid to the present and publishes /odom, the way a ros2_control
diff_drive_controller or a simulator's plugin serves ``cmd_vel`` / ``odom``.  Two shells:

- :class:`LagDriver` runs on a test :class:`rosgraph.Listener`'s node, spun by the test
  (issue 10's tests): commands act at once; topics, limits, QoS and stamps are its arguments.
- this file as a process (the identification tests): commands act DELAY after they arrive,
  one older than TIMEOUT counts as zero, limits TRUTH, 100 Hz odometry with seeded noise::

      python standin.py [--unstamped] [--seed N]      (ROS_DOMAIN_ID from the env)
"""
import argparse
import collections
import math
import sys
import time

import numpy as np
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

H_NS = 1_000_000  # [ns] integration grid
HOUR = 3600.0
ODOM_RATE = 100.0  # [Hz] the process
DELAY = 0.03  # [s] the process: from receiving a command to acting on it
TIMEOUT = 0.5  # [s] the process: a command older than this counts as zero
#: the process, per channel: tau [s], velocity limit [m/s | rad/s] or None, acceleration limit
TRUTH = {'v': (0.05, 0.4, None), 'w': (0.08, None, 4.0)}
NOISE = {'v': 0.01, 'w': 0.02, 'xy': 0.002, 'theta': 0.005}  # [m/s, rad/s, m, rad] std


def set_stamp(header, t: float) -> None:
    sec = int(t)
    header.stamp.sec, header.stamp.nanosec = sec, int(round((t - sec) * 1e9))


def error_msg(t: float, x_e: float, y_e: float, th_e: float) -> PoseStamped:
    """geometry_msgs/PoseStamped tracking error stamped ``t`` [s] (a test feeding the controller)."""
    m = PoseStamped()
    set_stamp(m.header, t)
    m.pose.position.x, m.pose.position.y = x_e, y_e
    m.pose.orientation.z, m.pose.orientation.w = math.sin(th_e / 2), math.cos(th_e / 2)
    return m


def odom_msg(t: float, x=0.0, y=0.0, th=0.0, v=0.0, w=0.0) -> Odometry:
    """nav_msgs/Odometry stamped ``t`` [s] (a test feeding /odom or /reference)."""
    m = Odometry()
    set_stamp(m.header, t)
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(th / 2), math.cos(th / 2)
    m.twist.twist.linear.x, m.twist.twist.angular.z = v, w
    return m


class Channel:
    """One velocity loop on the 1 ms grid: time constant ``tau`` [s], limits or None."""

    def __init__(self, tau, u_max=None, a_max=None):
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


class Robot:
    """A unicycle whose body velocities are two :class:`Channel` s, from ``t_ns`` [ns]."""

    def __init__(self, t_ns, pose, v: Channel, w: Channel):
        self.t_ns, self.pose, self.v, self.w = t_ns, tuple(pose), v, w

    def advance(self, now_ns, command) -> None:
        """Step the grid up to ``now_ns``; ``command(t_ns)`` is the (v, w) in force then."""
        h = H_NS * 1e-9
        while self.t_ns + H_NS <= now_ns:
            u_v, u_w = command(self.t_ns)
            v0, w0 = self.v.y, self.w.y
            v, w = self.v.step(u_v), self.w.step(u_w)
            x, y, th = self.pose
            mid = th + 0.25 * (w0 + w) * h
            self.pose = (x + 0.5 * (v0 + v) * math.cos(mid) * h,
                         y + 0.5 * (v0 + v) * math.sin(mid) * h, th + 0.5 * (w0 + w) * h)
            self.t_ns += H_NS


def odometry(t_ns, pose, v, w) -> Odometry:
    """nav_msgs/Odometry stamped ``t_ns`` [ns] of pose (x, y, theta) and twist (v, w)."""
    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(t_ns), 10**9)
    m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
    m.pose.pose.position.x, m.pose.pose.position.y = pose[0], pose[1]
    m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(pose[2] / 2), math.cos(pose[2] / 2)
    m.twist.twist.linear.x, m.twist.twist.angular.z = v, w
    return m


def _twist(msg):
    return msg.twist if hasattr(msg, 'header') else msg


class LagDriver:
    """The driver on a test's node; ``cmds`` holds (wall time, v, w) of every command.

    ``paused`` stops its odometry; ``future_once()`` sends one /odom stamped an hour
    ahead.  ``errors`` holds (wall time, x_e, y_e) from ``error_topic`` if given.
    """

    def __init__(self, node, cmd_topic='cmd_vel', odom_topic='odom', stamped=True,
                 pose=(0.0, 0.0, 0.0), tau=0.1, v_max=1.0, w_max=3.0, a_max=2.0,
                 alpha_max=8.0, rate=50.0, best_effort=False, error_topic=None):
        self.robot = Robot(time.monotonic_ns(), pose, Channel(tau, v_max, a_max),
                           Channel(tau, w_max, alpha_max))
        self.cmd, self.cmds, self.errors = (0.0, 0.0), [], []
        self.paused, self._future = False, False
        node.create_subscription(TwistStamped if stamped else Twist, cmd_topic, self._on_cmd, 100)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
                         else ReliabilityPolicy.RELIABLE)
        self.pub = node.create_publisher(Odometry, odom_topic, qos)
        if error_topic:
            node.create_subscription(PoseStamped, error_topic, lambda m: self.errors.append(
                (time.time(), m.pose.position.x, m.pose.position.y)), 100)
        node.create_timer(1.0 / rate, self._step)

    def _on_cmd(self, msg):
        twist = _twist(msg)
        self.cmd = (twist.linear.x, twist.angular.z)
        self.cmds.append((time.time(), *self.cmd))

    def future_once(self) -> None:
        self._future = True

    def _step(self):
        self.robot.advance(time.monotonic_ns(), lambda _t: self.cmd)
        if self.paused:
            return
        stamp = time.time() + (HOUR if self._future else 0.0)
        self._future = False
        self.pub.publish(odometry(stamp * 1e9, self.robot.pose, self.robot.v.y, self.robot.w.y))


class StandinDriver(Node):
    """The process's node: DELAY, TIMEOUT, limits TRUTH, ODOM_RATE odometry with NOISE."""

    def __init__(self, stamped, seed):
        super().__init__('standin_driver')
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(TwistStamped if stamped else Twist, 'cmd_vel', self._on_cmd, qos)
        self.pub = self.create_publisher(Odometry, 'odom', qos)
        self.rng = np.random.default_rng(seed)
        self.queue = collections.deque()  # (t_act [ns], t_rx [ns], v, w)
        self.cmd = (0, 0.0, 0.0)  # (t_rx, v, w) in force
        self.robot = Robot(self.get_clock().now().nanoseconds, (0.0, 0.0, 0.0),
                           Channel(*TRUTH['v']), Channel(*TRUTH['w']))
        self.create_timer(1.0 / ODOM_RATE, self._on_timer)

    def _on_cmd(self, msg):
        twist, t_rx = _twist(msg), self.get_clock().now().nanoseconds
        self.queue.append((t_rx + int(DELAY * 1e9), t_rx, twist.linear.x, twist.angular.z))

    def _command(self, t_ns):
        while self.queue and self.queue[0][0] <= t_ns:
            self.cmd = self.queue.popleft()[1:]
        fresh = t_ns - self.cmd[0] <= TIMEOUT * 1e9
        return (self.cmd[1], self.cmd[2]) if fresh else (0.0, 0.0)

    def _on_timer(self):
        r = self.robot
        r.advance(self.get_clock().now().nanoseconds, self._command)
        n = self.rng.standard_normal(5)
        pose = (r.pose[0] + NOISE['xy'] * n[0], r.pose[1] + NOISE['xy'] * n[1],
                r.pose[2] + NOISE['theta'] * n[2])
        self.pub.publish(odometry(r.t_ns, pose, r.v.y + NOISE['v'] * n[3],
                                  r.w.y + NOISE['w'] * n[4]))


def main():
    import rclpy
    p = argparse.ArgumentParser()
    p.add_argument('--unstamped', action='store_true', help='subscribe to Twist, not TwistStamped')
    p.add_argument('--seed', type=int, default=0)
    args = p.parse_args(rclpy.utilities.remove_ros_args(sys.argv)[1:])
    rclpy.init(args=sys.argv)  # --ros-args -r cmd_vel:=... as a real driver takes them
    return spin_until_stopped(StandinDriver(not args.unstamped, args.seed))


def spin_until_stopped(node) -> int:
    """Spin a stand-in's node until Ctrl-C or an external shutdown; destroy it; exit 0."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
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

"""The outside robot driver of bench_robot_loop: its own dynamics, its own clock readings.

A process on its own (as a robot's driver is), not a copy of our plant: per channel (v, w)
the command in force drives a first-order lag of time constant TAU, solved exactly over
each odometry period (y <- c + (y - c) exp(-dt / tau), the command c held), and the pose
integrates the unicycle with the mean of the old and new velocities, heading at mid-step.
A command older than TIMEOUT counts as zero, as a driver's command timeout does.

A thread publishes /odom (nav_msgs/Odometry, reliable, depth 10) at ``--rate`` Hz on
absolute deadlines of the steady clock; each message is stamped with the system time read
just before ``publish`` (the driver's publish time).  The main thread spins an rclpy
EventsExecutor with a raw /cmd_vel (TwistStamped) subscription; its callback reads the
system time first thing (the receipt), then decodes.  At the end (``--seconds`` elapsed or
SIGINT/SIGTERM) it writes ``--out`` JSON: ``odom`` [publish ns = stamp, ...] and
``cmd`` [[header stamp ns, receipt ns], ...] (the controller stamps a command with
its clock just before it publishes it).

Usage: ``python robot_loop_driver.py --out driver.json [--rate 100] [--seconds 30]``
(ROS_DOMAIN_ID from the environment).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import threading
import time

TAU = {'v': 0.08, 'w': 0.05}  # [s] velocity loop time constants
TIMEOUT = 0.5  # [s] a command older than this counts as zero


class LagUnicycle:
    """Pose (x, y, theta) driven by body velocities that lag the command (module docstring)."""

    def __init__(self):
        self.x = self.y = self.th = self.v = self.w = 0.0

    def advance(self, dt: float, v_cmd: float, w_cmd: float) -> None:
        v0, w0 = self.v, self.w
        self.v = v_cmd + (v0 - v_cmd) * math.exp(-dt / TAU['v'])
        self.w = w_cmd + (w0 - w_cmd) * math.exp(-dt / TAU['w'])
        v, w = 0.5 * (v0 + self.v), 0.5 * (w0 + self.w)
        mid = self.th + 0.5 * w * dt
        self.x += v * math.cos(mid) * dt
        self.y += v * math.sin(mid) * dt
        self.th += w * dt


class Driver:
    """The ROS side: /odom out, /cmd_vel in, both timed with the system clock."""

    def __init__(self, rate: float):
        import rclpy
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Odometry
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        rclpy.init()
        self.node = rclpy.create_node('robot_loop_driver')
        self.period = 1.0 / rate
        self.robot, self.command = LagUnicycle(), (0.0, 0.0, -math.inf)  # v, w, steady time
        self.odom_log, self.cmd_log = [], []
        self.lock, self.stop = threading.Lock(), threading.Event()
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                              history=HistoryPolicy.KEEP_LAST)
        self.msg_type, self.odom = TwistStamped, Odometry()
        self.odom.header.frame_id, self.odom.child_frame_id = 'odom', 'base_link'
        self.pub = self.node.create_publisher(Odometry, 'odom', reliable)
        self.node.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd,
                                      QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
                                      raw=True)

    def _on_cmd(self, data) -> None:  # no MessageInfo: rclpy's EventsExecutor fails on it
        received = time.time_ns()  # first: the receipt, before decoding
        from rclpy.serialization import deserialize_message
        msg = deserialize_message(data, self.msg_type)
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.cmd_log.append((stamp, received))
        with self.lock:
            self.command = (msg.twist.linear.x, msg.twist.angular.z, time.monotonic())

    def _publish(self) -> None:
        """One odometry period: advance the dynamics, stamp and publish /odom."""
        with self.lock:
            v_cmd, w_cmd, at = self.command
        if time.monotonic() - at > TIMEOUT:
            v_cmd = w_cmd = 0.0
        r = self.robot
        r.advance(self.period, v_cmd, w_cmd)
        m = self.odom
        m.pose.pose.position.x, m.pose.pose.position.y = r.x, r.y
        m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(r.th / 2), math.cos(r.th / 2)
        m.twist.twist.linear.x, m.twist.twist.angular.z = r.v, r.w
        now = time.time_ns()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(now, 1_000_000_000)
        self.pub.publish(m)
        self.odom_log.append(now)

    def publish_loop(self) -> None:
        deadline = time.monotonic()
        while not self.stop.is_set():
            deadline += self.period
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:  # late by more than a period: start again from now, not a burst
                deadline = time.monotonic()
            self._publish()

    def run(self, seconds: float) -> None:
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
        executor.add_node(self.node)
        thread = threading.Thread(target=self.publish_loop, daemon=True)
        thread.start()
        end = time.monotonic() + seconds
        while not self.stop.is_set() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        self.stop.set()
        thread.join(timeout=1.0)
        executor.shutdown()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--out', required=True, help='JSON file of the timings')
    p.add_argument('--rate', type=float, default=100.0, help='odometry rate [Hz] (default 100)')
    p.add_argument('--seconds', type=float, default=30.0, help='longest run [s] (default 30)')
    p.add_argument('--rt-priority', type=int, default=0,
                   help='SCHED_FIFO priority of this driver, as a ros2_control driver runs its loop '
                        '(0: normal scheduling, the default)')
    args = p.parse_args(argv)
    if args.rt_priority > 0:  # before rclpy starts its threads, so that they inherit it
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
    driver = Driver(args.rate)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: driver.stop.set())
    try:
        driver.run(args.seconds)
    finally:
        with open(args.out, 'w') as fh:
            json.dump({'odom': driver.odom_log, 'cmd': driver.cmd_log}, fh)
        driver.node.destroy_node()
        import rclpy
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

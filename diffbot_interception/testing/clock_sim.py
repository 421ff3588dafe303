"""A stand-in outside simulator (Gazebo-like) that owns /clock, at a chosen rate of real time.

Its own dynamics, written from issue 21 item 6's description, not a copy of our plant: a
unicycle whose velocities follow the last /cmd_vel through a first-order lag (``tau``),
integrated in sim-time steps of ``dt``; each step publishes /clock (sim time) and every
``odom_every`` steps /odom stamped with it.  ``rate`` is sim seconds per wall second (2: twice
real time).  :func:`run_graph` starts reference, error transform and controller as processes
with ``use_sim_time:=true`` against it, and returns the path error to the circle
of config/real_robot.yaml (used by test/graph/test_sim_time.py and benchmarks/bench_sim_time.py).
"""
from __future__ import annotations

import math
import signal
import sys
import time
from pathlib import Path

import numpy as np
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock

from diffbot_interception.testing.listener import Listener

START = 5.0   # [s] the simulator's sim time at its first step
YIELD = 0.002  # [s] the shortest wait for messages per step (wall)


class ClockSim:
    """The simulator, stepped by the test's own loop (:meth:`run`)."""

    def __init__(self, lis: Listener, rate: float, dt=0.01, tau=0.1, odom_every=2):
        self.lis, self.rate, self.dt, self.tau, self.odom_every = lis, rate, dt, tau, odom_every
        self.state = np.zeros(5)   # x, y, theta, v, w
        self.cmd = (0.0, 0.0)
        self.moving = 0            # non-zero commands heard
        self.lags = []             # sim time [s] from a command's stamp to its arrival
        self.t = START
        self.trace = []            # (sim time, x, y)
        node = lis.node
        self.clock_pub = node.create_publisher(Clock, 'clock', 10)
        self.odom_pub = node.create_publisher(Odometry, 'odom', 10)
        node.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd, 10)

    def _on_cmd(self, msg) -> None:
        if math.isfinite(msg.twist.linear.x) and math.isfinite(msg.twist.angular.z):
            self.cmd = (msg.twist.linear.x, msg.twist.angular.z)
            self.moving += self.cmd != (0.0, 0.0)
            self.lags.append(self.t - (msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9))

    def _step(self) -> None:
        x, y, th, v, w = self.state
        a = self.dt / self.tau
        v += a * (self.cmd[0] - v)
        w += a * (self.cmd[1] - w)
        x += v * math.cos(th + 0.5 * w * self.dt) * self.dt
        y += v * math.sin(th + 0.5 * w * self.dt) * self.dt
        th += w * self.dt
        self.state[:] = (x, y, th, v, w)
        self.t += self.dt

    def _stamp(self, header_or_clock) -> None:
        sec = int(self.t)
        header_or_clock.sec, header_or_clock.nanosec = sec, int(round((self.t - sec) * 1e9))

    def publish(self, k: int) -> None:
        c = Clock()
        self._stamp(c.clock)
        self.clock_pub.publish(c)
        if k % self.odom_every == 0:
            x, y, th, v, w = self.state
            m = Odometry()
            self._stamp(m.header.stamp)
            m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
            m.pose.pose.position.x, m.pose.pose.position.y = x, y
            m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(th / 2), math.cos(th / 2)
            m.twist.twist.linear.x, m.twist.twist.angular.z = v, w
            self.odom_pub.publish(m)
            self.trace.append((self.t, x, y))

    def run(self, sim_seconds: float) -> float:
        """Advance ``sim_seconds`` of sim time at ``rate`` x real time, spinning (commands
        heard) between steps; returns the rate achieved.  A step that comes late is not
        caught up in a burst: the schedule restarts from it (as a simulator's real-time
        factor drops when it cannot keep up), so the commands keep their latency."""
        wall0, t0, k = time.monotonic(), self.t, 0
        start, period = wall0, self.dt / self.rate
        while self.t - t0 < sim_seconds:
            self.publish(k)
            deadline = wall0 + (k + 1) * period
            while True:   # at least one wait of YIELD: a late simulator must not starve
                left = deadline - time.monotonic()   # the nodes it waits for
                self.lis.executor.spin_once(timeout_sec=max(YIELD, min(left, 0.005)))
                if left <= 0.0:
                    break
            if -left > period:   # late by more than a step: restart the schedule here
                wall0, k = time.monotonic() - (k + 1) * period, k
            self._step()
            k += 1
        return (self.t - t0) / (time.monotonic() - start)


def path_error(trace, t_from: float, centre=(0.0, 0.5), radius=0.5) -> float:
    """Mean distance [m] of the robot from the circle (real_robot.yaml's: anchored at the
    start pose (0, 0, 0), bending left, radius v_d / w_d = 0.5 m) after sim time t_from."""
    pts = np.array([(x, y) for t, x, y in trace if t >= t_from])
    if not len(pts):
        return math.inf
    return float(np.mean(np.abs(np.hypot(pts[:, 0] - centre[0], pts[:, 1] - centre[1]) - radius)))


def run_graph(spawn, tmp_path, domain: int, rate: float, sim_seconds: float = 8.0,
              tag: str = '', overrides=None) -> dict:
    """One run of reference, error transform and controller (processes, use_sim_time) against
    the simulator at ``rate``: ``path_error`` [m] (mean, after 1 s of sim time), ``achieved``
    (sim s per wall s), ``commands`` (non-zero commands heard per sim second)."""
    from diffbot_interception.core.params import dump_config, load_config
    profile = Path(__file__).resolve().parents[2] / 'config' / 'real_robot.yaml'
    cfg = load_config(profile, {'ros.mode': 'realtime', 'ros.start_time': 0.0,
                                    **(overrides or {})})
    params = tmp_path / f'params{tag}.yaml'
    dump_config(cfg, params)
    lis = Listener(domain, 'clock_sim')
    sim = ClockSim(lis, rate)
    procs = []
    try:
        for name in ('reference', 'error_transform', 'controller'):
            procs.append(spawn(f'{name}{tag}', [sys.executable, '-m', f'diffbot_interception.nodes.'
                                                f'{name}_node', '--ros-args', '--params-file',
                                                str(params), '-p', 'use_sim_time:=true'], domain))
        node = lis.node
        matched = lambda: (node.count_subscribers('/odom') >= 2 and node.count_subscribers('/clock') >= 3  # noqa: E731 (a local callable kept short)
                           and node.count_publishers('/cmd_vel') >= 1
                           and node.count_subscribers('/reference') >= 2)
        lis.spin_for(90.0, until=matched)   # the nodes up and matched: then time starts
        assert matched(), '\n'.join(p.log_path.read_text() for p in procs)
        t_start = sim.t
        achieved = sim.run(sim_seconds)
        assert sim.moving, '\n'.join(p.log_path.read_text() for p in procs)
        return {'rate': rate, 'achieved': achieved, 'commands': sim.moving / sim_seconds,
                'path_error': path_error(sim.trace, t_start + 1.0)}
    finally:
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            p.wait(timeout=20)
        lis.close()

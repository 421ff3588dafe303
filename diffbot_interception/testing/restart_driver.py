"""A stand-in driver that can restart: stop publishing for a while, come back reset to the origin.

Its own dynamics (not our plant, not test_standing's driver): a unicycle whose v and omega
follow the command through first-order lags of their own (TAU_V, TAU_W), clipped to V_MAX and
W_MAX; a command older than CMD_TIMEOUT counts as zero (the driver's own watchdog).  It
integrates on its timer (RATE, explicit Euler on the measured time step) and publishes
``odom`` (nav_msgs/Odometry, frame ``odom``, stamps from the wall clock) each tick.  Every
command heard on ``cmd_vel`` (geometry_msgs/TwistStamped) is kept as (monotonic s, v, w).

:meth:`restart` plays a driver process that dies and is started again: for ``outage`` [s]
nothing is published and the motors are off (the base coasts to rest at once, as a base
whose motor controller lost power is braked); afterwards the odometry starts from the origin
(x = y = theta = 0), the way a freshly started diff_drive_controller does.  :meth:`reset`
resets the odometry to the origin without a pause (a driver that re-initialises in place).
It runs on a test :class:`~diffbot_interception.testing.listener.Listener`'s node.
"""
from __future__ import annotations

import math
import time


class RestartingDriver:
    """cmd_vel in, odom out; ``s`` = [x, y, theta, v, w]; ``down_until``: monotonic s."""

    TAU_V, TAU_W, V_MAX, W_MAX, RATE, CMD_TIMEOUT = 0.12, 0.09, 1.0, 2.8, 40.0, 0.4

    def __init__(self, node):
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Odometry
        self.Odometry = Odometry
        self.s = [0.0, 0.0, 0.0, 0.0, 0.0]
        self.cmd, self.cmd_at, self.commands = (0.0, 0.0), -1.0, []   # (monotonic, v, w)
        self.down_until, self.restarts, self.published = None, 0, 0
        self.last = time.monotonic()
        self.pub = node.create_publisher(Odometry, 'odom', 100)
        node.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd, 100)
        node.create_timer(1.0 / self.RATE, self._step)

    def _on_cmd(self, msg):
        self.cmd, self.cmd_at = (msg.twist.linear.x, msg.twist.angular.z), time.monotonic()
        self.commands.append((self.cmd_at, *self.cmd))

    def restart(self, outage: float) -> float:
        """Go silent for ``outage`` [s], then come back at the origin; returns the monotonic
        time it went silent."""
        now = time.monotonic()
        self.down_until = now + outage
        return now

    def reset(self) -> None:
        """The odometry jumps to the origin now (no pause)."""
        self.s = [0.0, 0.0, 0.0, 0.0, 0.0]

    @property
    def down(self) -> bool:
        return self.down_until is not None

    def _step(self):
        now = time.monotonic()
        dt, self.last = min(now - self.last, 0.1), now
        if self.down_until is not None:
            if now < self.down_until:
                self.s[3] = self.s[4] = 0.0   # motors off: at rest
                return
            self.down_until, self.restarts = None, self.restarts + 1
            self.cmd_at = -1.0   # a started driver has no command in force
            self.s = [0.0, 0.0, 0.0, 0.0, 0.0]
        v_c, w_c = self.cmd if now - self.cmd_at < self.CMD_TIMEOUT else (0.0, 0.0)
        x, y, th, v, w = self.s
        v += (max(-self.V_MAX, min(self.V_MAX, v_c)) - v) * min(dt / self.TAU_V, 1.0)
        w += (max(-self.W_MAX, min(self.W_MAX, w_c)) - w) * min(dt / self.TAU_W, 1.0)
        x, y, th = x + v * math.cos(th) * dt, y + v * math.sin(th) * dt, th + w * dt
        self.s = [x, y, th, v, w]
        self._publish()

    def _publish(self):
        x, y, th, v, w = self.s
        msg = self.Odometry()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), 10**9)
        msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(th / 2), math.cos(th / 2)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, w
        self.pub.publish(msg)
        self.published += 1

    def commands_between(self, t0: float, t1: float) -> list:
        """The commands (t, v, w) heard in [t0, t1] (monotonic s)."""
        return [c for c in self.commands if t0 <= c[0] <= t1]

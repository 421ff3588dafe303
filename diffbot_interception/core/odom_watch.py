"""A driver restart, seen in its odometry: silence beyond a timeout, or a jump of the pose.

A driver that restarts stops publishing ``odom`` for a while and comes back with its
odometry reset (to the origin, usually): the frame the robot's pose and the active plan were
in is gone.  :class:`OdomWatch` gives the reason to end a goal (follow_path_node ends it
ABORTED with Nav2's ``TF_ERROR``: the robot pose cannot be had, as Nav2's controller server
answers when ``odom -> base_link`` is lost; README "Standing controller"):

- **silence**: no odometry message for longer than ``timeout`` [s] (on the arrival clock;
  ``navigation.odom_timeout``), once odometry has been heard at all (a goal sent before the
  driver's first message is the progress checker's to judge, as before);
- **jump**: between two consecutive messages the position moved further than ``jump`` [m]
  (``navigation.odom_jump``) plus what the messages' own speed explains over the time
  between them (``max(|v|) * gap``): a reset to the origin, or any discontinuity larger than
  plausible motion.

A stall of the judging process itself is not the driver's silence: rclpy's ActionServer turns
a navigator's 100,000-pose goal into Python objects on follow_path's executor for seconds,
and meanwhile no odometry callback runs, although the driver went on publishing (its messages
wait in the subscription's queue).  The node's steady timer calls :meth:`tick` whether a goal
is active or not; when two ticks are further apart than ``timeout``, the silence is counted
from the later one: a driver that did stop is still found, one timeout after the process runs
again.

Neither is judged while no goal is active (the caller asks :meth:`reason` only then); the
watch follows the odometry all the time, so a jump during idle does not count against the
next goal (its path is in the new frame).
"""
from __future__ import annotations

import math


class OdomWatch:
    """The odometry's continuity: :meth:`offer` each message, :meth:`reason` when judging."""

    def __init__(self, timeout: float, jump: float):
        self.timeout, self.jump = float(timeout), float(jump)
        self.last = None       # (arrival [s], x [m], y [m], |v| [m/s]) of the latest message
        self.jumped = ''       # the latest jump's description, until :meth:`clear`
        self.ticked = None     # [s] the judging process's latest :meth:`tick`
        self.resumed = -math.inf   # [s] the end of the latest stall of the judging process

    def offer(self, t: float, x: float, y: float, v: float) -> None:
        """One odometry message: arrival ``t`` [s] (steady or ROS clock), position [m],
        speed [m/s]."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return
        speed = abs(v) if math.isfinite(v) else 0.0
        if self.last is not None:
            t0, x0, y0, v0 = self.last
            moved, gap = math.hypot(x - x0, y - y0), max(t - t0, 0.0)
            allowed = self.jump + max(speed, v0) * gap
            if moved > allowed:
                self.jumped = (f'odometry jumped {moved:.2f} m in {gap:.2f} s, from '
                               f'({x0:.2f}, {y0:.2f}) to ({x:.2f}, {y:.2f}), beyond '
                               f'navigation.odom_jump = {self.jump:g} m plus its own speed: '
                               'a driver restart (odometry reset)?')
        self.last = (t, x, y, speed)

    def clear(self) -> None:
        """Forget a jump seen before now (a new goal starts in the frame of now)."""
        self.jumped = ''

    def silence(self, t: float) -> float:
        """Seconds [s] since the latest message at ``t``, or since the judging process last
        resumed from a stall if that is later; 0 before any message (not judged)."""
        return 0.0 if self.last is None else max(t - max(self.last[0], self.resumed), 0.0)

    def tick(self, t: float) -> None:
        """The judging process runs at ``t`` [s] (its steady timer): a gap beyond the timeout
        since the last tick was its own stall, not the driver's silence."""
        if self.ticked is not None and t - self.ticked > self.timeout:
            self.resumed = t   # held up: what the driver sent meanwhile is taken next
        self.ticked = t

    def reason(self, t: float) -> str:
        """'' while the odometry is continuous at ``t`` [s], else why it is not."""
        quiet = self.silence(t)
        if quiet > self.timeout:
            return (f'no odometry for {quiet:.1f} s (navigation.odom_timeout = '
                    f'{self.timeout:g} s): the driver stopped or restarts')
        return self.jumped

"""Issue 21 item 4: a held robot does not race (the reference's time scaling, realtime).

A stand-in driver of this test's own (wheel velocity loops, below) drives the robot profile's
1 m circle (config/real_robot.yaml: 0.3 m/s, anchored at the robot, 50 Hz, interception +
FOSMC) under ``bringup --no-plant``; 4.5 s into the run it holds the robot for 3 s (the
wheels slip: the body does not move, its odometry says so), then lets it go.  Measured here,
in the test process, from what the driver sees: the reference's distance to the robot, the
commanded speed after the release, and the distance of the robot to the circle the
/reference positions trace, before the hold and after it.  Without time scaling
(``scenario.lag_slow`` 0) the same run shows the issue's race, so the checks can fail.
"""
import math
import signal
import time

import numpy as np
import pytest

from diffbot_interception.core.paths.timed import path_error
from diffbot_interception.testing.rosgraph import Listener, next_domain, start_bringup

V_D = 0.3  # [m/s] config/real_robot.yaml's scenario.v_d
HOLD_AT, HOLD_FOR, RUN_FOR = 4.5, 3.0, 14.0  # [s] from the first non-zero command


class HeldBase:
    """A stand-in two-wheel base: each wheel's ground speed follows its setpoint through a
    velocity loop of 60 ms (left) and 80 ms (right), at most 0.6 m/s; track 0.2 m; 50 Hz
    odometry from the wheels' motion.  ``held``: the body is blocked (the wheels slip in
    place: no motion, and the odometry, a tracking camera's say, reports none)."""

    TRACK, TAU, U_MAX, RATE = 0.2, (0.06, 0.08), 0.6, 50.0

    def __init__(self, lis):
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Odometry
        self.Odometry, self.lis = Odometry, lis
        self.pose, self.wheels, self.cmd = [0.0, 0.0, 0.0], [0.0, 0.0], (0.0, 0.0)
        self.held, self.first_cmd = False, None
        self.log, self.cmds, self.refs = [], [], []  # (wall [s], ...)
        self.pub = lis.node.create_publisher(Odometry, 'odom', 100)
        lis.node.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd, 100)
        lis.node.create_subscription(Odometry, 'reference', self._on_ref, 100)
        lis.node.create_timer(1.0 / self.RATE, self._step)

    def _on_cmd(self, msg):
        self.cmd = (msg.twist.linear.x, msg.twist.angular.z)
        now = time.monotonic()
        if self.first_cmd is None and self.cmd != (0.0, 0.0):
            self.first_cmd = now
        self.cmds.append((now, *self.cmd))

    def _on_ref(self, msg):
        self.refs.append((time.monotonic(), msg.pose.pose.position.x, msg.pose.pose.position.y))

    def _step(self):
        dt = 1.0 / self.RATE
        v_c, w_c = self.cmd
        targets = (v_c - 0.5 * self.TRACK * w_c, v_c + 0.5 * self.TRACK * w_c)
        for i in (0, 1):
            u = max(-self.U_MAX, min(self.U_MAX, targets[i]))
            self.wheels[i] += (u - self.wheels[i]) * (1.0 - math.exp(-dt / self.TAU[i]))
        v, w = 0.5 * sum(self.wheels), (self.wheels[1] - self.wheels[0]) / self.TRACK
        if self.held:
            v = w = 0.0
        x, y, th = self.pose
        self.pose = [x + v * math.cos(th + 0.5 * w * dt) * dt, y + v * math.sin(th + 0.5 * w * dt) * dt,
                     th + w * dt]
        msg = self.Odometry()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), 10**9)
        msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
        msg.pose.pose.position.x, msg.pose.pose.position.y = self.pose[0], self.pose[1]
        msg.pose.pose.orientation.z = math.sin(self.pose[2] / 2)
        msg.pose.pose.orientation.w = math.cos(self.pose[2] / 2)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, w
        self.pub.publish(msg)
        self.log.append((time.monotonic(), self.pose[0], self.pose[1]))


def held_run(tmp_path, *settings):
    """(driver, release time [s]) of one run of the profile with a 3 s hold in it."""
    domain = next_domain()
    lis = Listener(domain)
    base = HeldBase(lis)
    proc = start_bringup(tmp_path / 'run', '--no-plant', '--no-record', '--config', 'config/real_robot.yaml',
                         '--startup-delay', '3', '--duration', '40', *settings, domain=domain)
    try:
        assert lis.spin_for(40.0, until=lambda: base.first_cmd is not None or proc.poll() is not None)
        assert base.first_cmd is not None, proc.communicate(timeout=30)
        lis.spin_for(HOLD_AT)
        base.held = True
        lis.spin_for(HOLD_FOR)
        base.held, released = False, time.monotonic()
        lis.spin_for(RUN_FOR - HOLD_AT - HOLD_FOR)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        lis.close()
    assert proc.returncode in (0, 130), err + out
    return base, released


def measures(base, released):
    """Distances [m] and speeds of the run around the hold (module docstring)."""
    odom, refs, cmds = (np.array(a) for a in (base.log, base.refs, base.cmds))
    ref_at = np.column_stack([np.interp(odom[:, 0], refs[:, 0], refs[:, c]) for c in (1, 2)])
    lead = np.hypot(*(ref_at - odom[:, 1:]).T)
    err = path_error(refs[:, 1:], odom[:, 1:])
    t0, hold = base.first_cmd, released - HOLD_FOR
    before = (odom[:, 0] > t0 + 2.0) & (odom[:, 0] < hold)  # settled, not yet held
    after = odom[:, 0] > released
    return {'lead': float(lead[odom[:, 0] > t0 + 2.0].max()),
            'v_after': float(cmds[cmds[:, 0] > released, 1].max()),
            'err_before': float(err[before].max()), 'err_after': float(err[after].max())}


@pytest.mark.timeout(180)
def test_a_held_robot_resumes_along_the_path_at_its_speed(tmp_path):
    """With the profile's time scaling as shipped (lag_slow 5 mm, lag_stop 75 mm): the reference stays
    within 0.3 m of the robot, the commanded speed after the release within 1.1 x v_d, and
    the path error after it no worse than before the hold + 0.05 m.  Without it the
    reference races ahead (the issue's 0.82 m) and the robot is commanded at its limit."""
    base, released = held_run(tmp_path / 'scaled')
    m = measures(base, released)
    print('time scaling:', m)
    assert m['lead'] < 0.3, m
    assert m['v_after'] <= 1.1 * V_D, m
    assert m['err_after'] <= m['err_before'] + 0.05, m
    base, released = held_run(tmp_path / 'clock', '--set', 'scenario.lag_slow=0')
    raced = measures(base, released)
    print('on the clock:', raced)
    assert raced['lead'] > 0.6 and raced['v_after'] > 1.3 * V_D, raced

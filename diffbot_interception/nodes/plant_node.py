"""plant_node: the torque-level robot of Figure 2 behind a real driver's contract.

``/cmd_vel`` in; ``/odom`` (nav_msgs/Odometry), ``/wheel_states`` (sensor_msgs/JointState:
wheel angles, speeds, torques as effort) and ``/perturbation`` (TwistStamped, eq. 30)
out.  Inside: the dynamic controller and the integration of (8)-(9) of the core.
lockstep: owns /clock; integrates one control period per command stamped with the
current step.  realtime: integrates to the wall clock on a timer; a command older than
``ros.cmd_vel_timeout`` brakes to zero, a non-finite one is dropped.
"""
import time

import numpy as np
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ..core.dynamics import pack_dynamics, pack_perturbation, pack_robot, plant_interval, wheel_speeds
from ..core.timebase import NS_PER_S, Timing, seconds
from .. import cdr
from ..messages import stamp_ns, twist_of
from ._common import DATA_QOS, ConfiguredNode, WARN_PERIOD, all_finite, run_node


WHEELS = ('right_wheel_joint', 'left_wheel_joint')  # /wheel_states joint names
PROGRESS_NS = NS_PER_S  # log the scenario time every simulated second
#: lockstep start gate: subscribers the graph's own nodes have on each topic
GRAPH_SUBSCRIBERS = {'odom': 1, 'clock': 1, 'reference': 2, 'tracking_error': 1, 'cmd_vel': 1,
                     'wheel_states': 0, 'perturbation': 0}
START_WAIT, SETTLE = 10.0, 0.3  # [s]


class PlantNode(ConfiguredNode):
    SECTIONS = ('robot', 'plant', 'scenario', 'dynamics', 'perturbation')

    def __init__(self, node_name: str = 'plant', **kwargs):
        super().__init__(node_name, **kwargs)
        c, sc = self.cfg, self.cfg.scenario
        self.rp_nom = pack_robot(c.robot)
        self.rp_true = pack_robot(c.robot, c.plant.mass_scale, c.plant.inertia_scale)
        self.dp, self.qp = pack_dynamics(c.dynamics), pack_perturbation(c.perturbation)
        self.s = np.array([sc.x0, sc.y0, sc.theta0, 0.0, 0.0, 0.0, 0.0])
        self.timing = Timing.of(sc)
        self.dtc, self.dtp, self.end_ns = self.timing.dtc_ns, self.timing.dtp_ns, self.timing.end_ns
        self.t_ns, self.finished, self.lockstep = 0, False, c.ros.mode == 'lockstep'
        self.cmd = (0.0, 0.0, None)  # v, w, receive time [ns]
        plant_interval(*self.s, 0.0, 0.0, 0, 1, self.dtp, self.rp_nom, self.rp_true,
                       self.dp, self.qp)  # load the compiled kernel now, not at t = 0
        self.odom_pub = self.publisher(Odometry, 'odom', DATA_QOS)
        self.wheel_pub = self.publisher(JointState, 'wheel_states', DATA_QOS)
        self.pert_pub = self.publisher(TwistStamped, 'perturbation', DATA_QOS)
        cmd_type = TwistStamped if c.ros.cmd_vel_stamped else Twist
        self.subscription(cmd_type, 'cmd_vel', self._on_cmd, DATA_QOS)
        if self.lockstep:
            self.clock_pub = self.publisher(Clock, 'clock', DATA_QOS)
            self.sent_ns = -1
            self.started, self.ready_at, self.created_at = False, None, time.monotonic()
            self.create_timer(c.ros.lockstep_resend, self._resend)
            self.create_timer(0.05, self._start)
        else:
            self.create_timer(self.publish_period(), self._on_timer)
            self._publish_state(self.t_ns)

    def _start(self) -> None:
        """lockstep: publish step 0 once the graph (and a recorder) listens on every topic.

        Waits at most START_WAIT, then starts anyway, naming what was missing.
        """
        if self.started:
            return
        extra = self.cfg.ros.wait_for_subscribers
        missing = [t for t, n in GRAPH_SUBSCRIBERS.items() if self.count_subscribers(t) < n + extra]
        now = time.monotonic()
        self.ready_at = None if missing else (self.ready_at or now)
        waited = now - self.created_at
        if missing and waited < START_WAIT:
            return
        if self.ready_at is not None and now - self.ready_at < SETTLE and waited < START_WAIT:
            return  # every reader is known; give the writers a moment to match them
        if missing:
            self.get_logger().warn(f'starting without subscribers on {", ".join(missing)} '
                                   f'after {START_WAIT:.0f} s')
        self.started = True
        self._publish_state(self.t_ns)

    def _on_cmd(self, msg) -> None:
        v, w = twist_of(msg)
        if not self.lockstep:
            if all_finite(v, w):
                self.cmd = (v, w, self.get_clock().now().nanoseconds)
            else:
                self.get_logger().warn('non-finite /cmd_vel dropped',
                                       throttle_duration_sec=WARN_PERIOD)
            return
        if not self.started or (hasattr(msg, 'header') and stamp_ns(msg.header.stamp) != self.t_ns):
            return  # a command for another step (a re-sent one)
        if not all_finite(v, w):
            self.get_logger().warn('non-finite /cmd_vel: this step brakes',
                                   throttle_duration_sec=WARN_PERIOD)
            v = w = 0.0
        if self.t_ns >= self.end_ns:
            self.finished = True
            return
        self._integrate(v, w, self.timing.n_sub)

    def _integrate(self, v, w, n_sub) -> None:
        """Advance one interval; publish the new state first (the graph waits for it)."""
        t0 = self.t_ns
        js = self._wheel_msg(t0 + self.t0_ns)  # wheel angles and speeds at the interval start
        out = plant_interval(*self.s, v, w, t0, n_sub, self.dtp, self.rp_nom, self.rp_true,
                             self.dp, self.qp)
        self.s[:] = out[:7]
        self.t_ns += n_sub * self.dtp
        self._publish_state(self.t_ns)
        self._publish_inputs(js, t0 + self.t0_ns, *out[7:])
        if self.t_ns // PROGRESS_NS != t0 // PROGRESS_NS:
            self.get_logger().info(f'progress: t = {seconds(self.t_ns):.1f} of '
                                   f'{seconds(self.end_ns):.1f} s')

    def _resend(self) -> None:
        if self.started and self.sent_ns == self.t_ns:
            self._publish_state(self.t_ns)
        self.sent_ns = self.t_ns

    def _on_timer(self) -> None:
        target = self.get_clock().now().nanoseconds - self.t0_ns
        if target < 0:
            return self._publish_state(self.t_ns)
        v, w, recv = self.cmd
        if recv is None or seconds(self.get_clock().now().nanoseconds - recv) > self.cfg.ros.cmd_vel_timeout:
            if recv is not None:
                self.get_logger().warn('cmd_vel timed out: braking to zero',
                                       throttle_duration_sec=WARN_PERIOD)
            v = w = 0.0
        n_sub = min((target - self.t_ns) // self.dtp, (self.end_ns - self.t_ns) // self.dtp)
        if n_sub > 0:
            self._integrate(v, w, n_sub)
        else:
            self._publish_state(self.t_ns)
        self.finished = self.t_ns >= self.end_ns

    def _publish_state(self, t_ns: int) -> None:
        """/odom (and /clock in lockstep) as CDR bytes (:mod:`..cdr`: no message objects)."""
        stamp = t_ns + self.t0_ns
        x, y, th, v, w = self.s[:5]
        ros = self.cfg.ros
        self.odom_pub.publish(cdr.odometry(stamp, ros.odom_frame, ros.base_frame, x, y, th, v, w))
        if self.lockstep:  # after /odom: the graph's critical path starts with /odom
            self.clock_pub.publish(cdr.clock(stamp))

    def _wheel_msg(self, stamp) -> tuple:
        """(stamp, wheel angles, wheel speeds) now; the torques are added once computed."""
        return (stamp, (float(self.s[5]), float(self.s[6])),
                tuple(float(s) for s in wheel_speeds(self.s[3], self.s[4], self.rp_true)))

    def _publish_inputs(self, js, stamp, tau_r, tau_l, dv, dw) -> None:
        """/wheel_states (torques of the interval from ``stamp``) and /perturbation."""
        frame = self.cfg.ros.base_frame
        self.wheel_pub.publish(cdr.joint_state(js[0], frame, WHEELS, js[1], js[2], (tau_r, tau_l)))
        self.pert_pub.publish(cdr.twist(dv, dw, stamp, frame))


def main(argv=None):
    raise SystemExit(run_node(PlantNode, argv))


if __name__ == '__main__':
    main()

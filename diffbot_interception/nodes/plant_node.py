"""plant_node: the robot of Figure 2 behind a real driver's contract.

``/cmd_vel`` in; ``/odom`` (nav_msgs/Odometry), ``/wheel_states`` (sensor_msgs/JointState:
wheel angles, speeds, torques as effort) and ``/perturbation`` (TwistStamped, eq. 30)
out.  Inside: the core's driver (``plant.model``: the dynamic controller and (8)-(9),
or a first-order velocity lag; command delays) and its odometry (noise, hold).
lockstep: owns /clock; integrates one control period per command stamped with the
current step.  realtime: integrates to the wall clock on a timer; a command older than
``ros.cmd_vel_timeout`` brakes to zero, a non-finite one is dropped.  The dynamic
controller's gains and limits (``dynamics.*``) can change at run time; ``/tf`` carries
odom -> base_link where tf2_msgs is installed (:mod:`.viz`).
The run ends at ``scenario.duration``, or earlier once the reference of the latched
``/reference_plan`` holds a path's end and the robot is within ``path.goal_tolerance`` of it
(lockstep: at the step whose command finds it there, as the offline simulator ends it).
"""

import numpy as np
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from diffbot_interception.core.driver import drive_interval, history_length, ideal_sensing, pack_driver, sensed_pose
from diffbot_interception.core.dynamics import pack_dynamics, pack_perturbation, pack_robot, wheel_speeds
from diffbot_interception.core.timebase import NS_PER_S, Timing, seconds
from diffbot_interception.core.trajectories import goal_reached, reference_end
from diffbot_interception.nodes.base import ConfiguredNode
from diffbot_interception.nodes.diagnostics import WARN
from diffbot_interception.nodes.inputs import all_finite
from diffbot_interception.nodes.process import run_node
from diffbot_interception.nodes.start_gate import StartGate
from diffbot_interception.nodes.topics import DATA_QOS, LATCHED_QOS, WARN_PERIOD
from diffbot_interception.nodes.viz import OdomTf
from diffbot_interception.wire import cdr
from diffbot_interception.wire.messages import plan_of, stamp_ns, twist_of

WHEELS = ('right_wheel_joint', 'left_wheel_joint')  # /wheel_states joint names
PROGRESS_NS = NS_PER_S  # log the scenario time every simulated second
#: the plant's events counted for /diagnostics
REJECTED, TIMEOUTS, RESENT = EVENTS = ('non-finite /cmd_vel', 'cmd_vel timeouts (braking)',
                                       'lockstep steps re-sent')


class PlantNode(ConfiguredNode):
    SECTIONS = ('robot', 'plant', 'sensing', 'scenario', 'path', 'dynamics', 'perturbation')
    LIVE = ('dynamics',)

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
        #: set (composed runner, on a signal): lockstep steps no more, so the executor idles
        self.halted = False
        self.cmd = (0.0, 0.0, None)  # v, w, receive time [ns]
        self.pp = pack_driver(c.plant, c.sensing, sc.dt_plant)
        self.hist = np.zeros((history_length(self.pp, self.timing.n_sub), 2))
        self.hist_k = -1  # last control step written into hist
        self.meas, self.meas_block = self.s[:5].copy(), -1  # odometry held between refreshes
        self._drive(0.0, 0.0, 0, 0)  # load the compiled kernels now, not at t = 0
        sensed_pose(0.0, 0.0, 0.0, 0, self.pp)
        self.odom_pub = self.publisher(Odometry, 'odom', DATA_QOS)
        self.wheel_pub = self.publisher(JointState, 'wheel_states', DATA_QOS)
        self.pert_pub = self.publisher(TwistStamped, 'perturbation', DATA_QOS)
        cmd_type = TwistStamped if c.ros.cmd_vel_stamped else Twist
        self.subscription(cmd_type, 'cmd_vel', self._on_cmd, DATA_QOS)
        self.tf = OdomTf.create(self)
        self.goal = None  # (end of core.trajectories.reference_end, epoch [ns]) of a path
        self.create_subscription(Float64MultiArray, 'reference_plan', self._on_plan, LATCHED_QOS)
        if self.lockstep:
            self.clock_pub = self.publisher(Clock, 'clock', DATA_QOS)
            self.sent_ns = -1
            self.started = False
            self.start_gate = StartGate(self, self.tf is not None)
            self.create_timer(c.ros.lockstep_resend, self._resend)
            self.create_timer(0.05, self._start)
        else:
            self.create_timer(self.publish_period(), self._on_timer)
            self._publish_state(self.t_ns)

    def pack(self, cfg) -> dict:
        return {'dp': pack_dynamics(cfg.dynamics)}

    def diagnose(self, d) -> tuple:
        """WARN while lockstep waits for its subscribers, and on dropped or late commands."""
        checks = [(WARN, f'{key}: {d.delta(key)}') for key in EVENTS if d.delta(key)]
        if self.lockstep and not self.started:
            checks.append((WARN, 'lockstep: waiting for the graph\'s subscribers'))
        values = {key: d.total(key) for key in EVENTS}
        values['t [s]'] = seconds(self.t_ns)
        return checks, values

    def _start(self) -> None:
        """lockstep: publish step 0 once the graph (and a recorder) listens on every topic."""
        if not self.started and self.start_gate.open():
            self.started = True
            self._publish_state(self.t_ns)

    def _on_cmd(self, msg) -> None:
        v, w = twist_of(msg)
        if not self.lockstep:
            if all_finite(v, w):
                self.cmd = (v, w, self.get_clock().now().nanoseconds)
            else:
                self.diagnostics.count(REJECTED)
                self.get_logger().warn('non-finite /cmd_vel dropped',
                                       throttle_duration_sec=WARN_PERIOD)
            return
        if self.halted:
            return
        if not self.started or (hasattr(msg, 'header') and stamp_ns(msg.header.stamp) != self.t_ns):
            return  # a command for another step (a re-sent one)
        if not all_finite(v, w):
            self.diagnostics.count(REJECTED)
            self.get_logger().warn('non-finite /cmd_vel: this step brakes',
                                   throttle_duration_sec=WARN_PERIOD)
            v = w = 0.0
        if self.t_ns >= self.end_ns or self._at_goal():
            self.finished = True
            return
        self._integrate(v, w, self.timing.n_sub)

    def _drive(self, v, w, t0, n_sub):
        """The driver over n_sub plant steps from t0 [ns] (core.driver.drive_interval)."""
        return drive_interval(*self.s, v, w, self.hist, t0 // self.dtp, n_sub, self.timing.n_sub,
                              t0, self.dtp, self.rp_nom, self.rp_true, self.dp, self.qp, self.pp)

    def _on_plan(self, msg) -> None:
        plan = plan_of(msg)
        if plan is not None:
            end = reference_end(plan[0])
            self.goal = None if end is None else (end, plan[1])

    def _at_goal(self) -> bool:
        """The reference holds a path's end and the robot is within path.goal_tolerance."""
        if self.goal is None:
            return False
        end, epoch = self.goal
        t = seconds(self.t_ns + self.t0_ns - epoch)
        if not goal_reached(end, t, self.s[0], self.s[1], self.cfg.path.goal_tolerance):
            return False
        self.get_logger().info(f'goal reached at t = {seconds(self.t_ns):.3f} s: the run ends')
        return True

    def _integrate(self, v, w, n_sub) -> None:
        """Advance one interval; publish the new state first (the graph waits for it).

        The command is written into the driver's history for every control step from the
        last one written to the current one (lockstep: exactly the current one).
        """
        t0 = self.t_ns
        self.live.apply(t0 + self.t0_ns)
        js = self._wheel_msg(t0 + self.t0_ns)  # wheel angles and speeds at the interval start
        k = t0 // self.dtc
        for kk in range(max(self.hist_k + 1, k - len(self.hist) + 1), k + 1):
            self.hist[kk % len(self.hist)] = v, w
        self.hist_k = max(self.hist_k, k)
        out = self._drive(v, w, t0, n_sub)
        self.s[:] = out[:7]
        self.t_ns += n_sub * self.dtp
        self._publish_state(self.t_ns)
        self._publish_inputs(js, t0 + self.t0_ns, *out[7:11])
        if self.t_ns // PROGRESS_NS != t0 // PROGRESS_NS:
            self.get_logger().info(f'progress: t = {seconds(self.t_ns):.1f} of '
                                   f'{seconds(self.end_ns):.1f} s')

    def _resend(self) -> None:
        if self.started and not self.halted and self.sent_ns == self.t_ns:
            self.diagnostics.count(RESENT)
            self._publish_state(self.t_ns)
        self.sent_ns = self.t_ns

    def _on_timer(self) -> None:
        target = self.get_clock().now().nanoseconds - self.t0_ns
        if target < 0:
            return self._publish_state(self.t_ns)
        v, w, recv = self.cmd
        if recv is None or seconds(self.get_clock().now().nanoseconds - recv) > self.cfg.ros.cmd_vel_timeout:
            if recv is not None:
                self.diagnostics.count(TIMEOUTS)
                self.get_logger().warn('cmd_vel timed out: braking to zero',
                                       throttle_duration_sec=WARN_PERIOD)
            v = w = 0.0
        n_sub = min((target - self.t_ns) // self.dtp, (self.end_ns - self.t_ns) // self.dtp)
        if n_sub > 0:
            self._integrate(v, w, n_sub)
        else:
            self._publish_state(self.t_ns)
        self.finished = self.t_ns >= self.end_ns or self._at_goal()

    def _odometry(self, t_ns: int):
        """What /odom reports at t_ns: the true state, or noisy and held (core.driver)."""
        if ideal_sensing(self.pp):
            return self.s[:5]
        k = t_ns // self.dtc
        block = k // self.cfg.sensing.odom_every
        if block != self.meas_block:
            self.meas[:3] = sensed_pose(*self.s[:3], k, self.pp)
            self.meas[3:] = self.s[3:5]
            self.meas_block = block
        return self.meas

    def _publish_state(self, t_ns: int) -> None:
        """/odom (and /clock in lockstep) as CDR bytes (:mod:`..cdr`: no message objects)."""
        stamp = t_ns + self.t0_ns
        x, y, th, v, w = self._odometry(t_ns)
        ros = self.cfg.ros
        self.odom_pub.publish(cdr.odometry(stamp, ros.odom_frame, ros.base_frame, x, y, th, v, w),
                              stamp_ns=stamp)
        if self.tf is not None:
            self.tf.publish(stamp, x, y, th)
        if self.lockstep:  # after /odom: the graph's critical path starts with /odom
            self.clock_pub.publish(cdr.clock(stamp), stamp_ns=stamp)

    def _wheel_msg(self, stamp) -> tuple:
        """(stamp, wheel angles, wheel speeds) now; the torques are added once computed."""
        return (stamp, (float(self.s[5]), float(self.s[6])),
                tuple(float(s) for s in wheel_speeds(self.s[3], self.s[4], self.rp_true)))

    def _publish_inputs(self, js, stamp, tau_r, tau_l, dv, dw) -> None:
        """/wheel_states (torques of the interval from ``stamp``) and /perturbation."""
        frame = self.cfg.ros.base_frame
        self.wheel_pub.publish(cdr.joint_state(js[0], frame, WHEELS, js[1], js[2], (tau_r, tau_l)),
                               stamp_ns=js[0])
        self.pert_pub.publish(cdr.twist(dv, dw, stamp, frame), stamp_ns=stamp)


def main(argv=None):
    raise SystemExit(run_node(PlantNode, argv))


if __name__ == '__main__':
    main()

"""plant_node: the robot of Figure 2 behind a real driver's contract.

``/cmd_vel`` in; ``/odom`` (nav_msgs/Odometry), ``/wheel_states`` (sensor_msgs/JointState:
wheel angles, speeds, torques as effort) and ``/perturbation`` (TwistStamped, eq. 30)
out.  Inside: the core's driver (``plant.model``: the dynamic controller and (8)-(9),
or a first-order velocity lag; command delays) and its odometry (noise, hold), stepped by
:class:`..core.plant_run.PlantRun`.
lockstep: owns /clock; integrates one control period per command stamped with the
current step.  realtime: integrates to the wall clock on a timer; a command older than
``ros.cmd_vel_timeout`` brakes to zero, a non-finite one is dropped.  The dynamic
controller's gains and limits (``dynamics.*``) can change at run time; ``/tf`` carries
odom -> base_link where tf2_msgs is installed (:mod:`.viz`).
The run ends at ``scenario.duration``, or earlier once the reference of the latched
``/reference_plan`` holds a path's end and the robot is within ``path.goal_tolerance`` of it
(lockstep: at the step whose command finds it there, as the offline simulator ends it).
"""

from geometry_msgs.msg import Twist, TwistStamped
from std_msgs.msg import Float64MultiArray

from diffbot_interception.core.dynamics import pack_dynamics
from diffbot_interception.core.plant_run import CommandHold, PlantRun
from diffbot_interception.core.timebase import NS_PER_S, seconds
from diffbot_interception.nodes.base import ConfiguredNode
from diffbot_interception.nodes.diagnostics import WARN
from diffbot_interception.nodes.inputs import all_finite
from diffbot_interception.nodes.plant_topics import PlantTopics
from diffbot_interception.nodes.process import run_node
from diffbot_interception.nodes.start_gate import StartGate
from diffbot_interception.nodes.topics import DATA_QOS, LATCHED_QOS, WARN_PERIOD
from diffbot_interception.wire.messages import plan_of_cdr, stamp_ns, twist_of

PROGRESS_NS = NS_PER_S  # log the scenario time every simulated second
#: the plant's events counted for /diagnostics
REJECTED, TIMEOUTS, RESENT = EVENTS = ('non-finite /cmd_vel', 'cmd_vel timeouts (braking)',
                                       'lockstep steps re-sent')


class PlantNode(ConfiguredNode):
    SECTIONS = ('robot', 'plant', 'sensing', 'scenario', 'path', 'dynamics', 'perturbation',
                'controller')  # controller.name: who listens at the start gate
    LIVE = ('dynamics',)

    def __init__(self, node_name: str = 'plant', **kwargs):
        super().__init__(node_name, **kwargs)
        c = self.cfg
        self.dp = pack_dynamics(c.dynamics)
        self.robot = PlantRun(c, self.t0_ns, self.dp)  # loads the compiled kernels now, not at t = 0
        self.finished, self.lockstep = False, c.ros.mode == 'lockstep'
        #: set (composed runner, on a signal): lockstep steps no more, so the executor idles
        self.halted = False
        self.cmd = CommandHold(c.ros.cmd_vel_timeout)  # realtime: the command in force
        self.topics = PlantTopics(self, self.lockstep)
        self.tf = self.topics.tf  # None without tf2_msgs
        cmd_type = TwistStamped if c.ros.cmd_vel_stamped else Twist
        self.subscription(cmd_type, 'cmd_vel', self._on_cmd, DATA_QOS)
        self.create_subscription(Float64MultiArray, 'reference_plan', self._on_plan, LATCHED_QOS,
                                 raw=True)  # CDR bytes: wire.messages.plan_of_cdr
        if self.lockstep:
            self.sent_ns, self.started = -1, False
            self.start_gate = StartGate(self, self.tf is not None)
            self.create_timer(c.ros.lockstep_resend, self._resend)
            self.create_timer(0.05, self._start)
        else:
            self.create_timer(self.publish_period(), self._on_timer)
            self._publish_state(self.robot.t_ns)

    def pack(self, cfg) -> dict:
        return {'dp': pack_dynamics(cfg.dynamics)}

    def diagnose(self, d) -> tuple:
        """WARN while lockstep waits for its subscribers, and on dropped or late commands."""
        checks = [(WARN, f'{key}: {d.delta(key)}') for key in EVENTS if d.delta(key)]
        if self.lockstep and not self.started:
            checks.append((WARN, 'lockstep: waiting for the graph\'s subscribers'))
        values = {key: d.total(key) for key in EVENTS}
        values['t [s]'] = seconds(self.robot.t_ns)
        return checks, values

    def _start(self) -> None:
        """lockstep: publish step 0 once the graph (and a recorder) listens on every topic."""
        if not self.started and self.start_gate.open():
            self.started = True
            self._publish_state(self.robot.t_ns)

    def _on_cmd(self, msg) -> None:
        v, w = twist_of(msg)
        if not self.lockstep:
            if all_finite(v, w):
                self.cmd.take(v, w, self.get_clock().now().nanoseconds)
            else:
                self.diagnostics.count(REJECTED)
                self.get_logger().warn('non-finite /cmd_vel dropped', throttle_duration_sec=WARN_PERIOD)
            return
        if self.halted or self.finished:  # the run is over (its goal logged once)
            return
        if not self.started or (hasattr(msg, 'header') and stamp_ns(msg.header.stamp) != self.robot.t_ns):
            return  # a command for another step (a re-sent one)
        if not all_finite(v, w):
            self.diagnostics.count(REJECTED)
            self.get_logger().warn('non-finite /cmd_vel: this step brakes', throttle_duration_sec=WARN_PERIOD)
            v = w = 0.0
        if self.robot.over or self._at_goal():
            self.finished = True
            return
        self._integrate(v, w, self.robot.timing.n_sub)

    def _on_plan(self, msg: bytes) -> None:
        plan = plan_of_cdr(msg)
        if plan is not None:
            self.robot.set_plan(*plan)

    def _at_goal(self) -> bool:
        """The reference holds a path's end and the robot is within path.goal_tolerance."""
        if not self.robot.at_goal():
            return False
        self.get_logger().info(f'goal reached at t = {seconds(self.robot.t_ns):.3f} s: the run ends')
        return True

    def _integrate(self, v, w, n_sub) -> None:
        """Advance one interval; publish the new state first (the graph waits for it)."""
        t0 = self.robot.t_ns
        self.live.apply(t0 + self.t0_ns)
        wheels, inputs = self.robot.advance(v, w, n_sub, self.dp)  # the wheels at the interval start
        t_ns = self.robot.t_ns
        self._publish_state(t_ns)
        self.topics.inputs(t0 + self.t0_ns, wheels, *inputs)
        if t_ns // PROGRESS_NS != t0 // PROGRESS_NS:
            self.get_logger().info(f'progress: t = {seconds(t_ns):.1f} of {seconds(self.robot.end_ns):.1f} s')

    def _resend(self) -> None:
        if self.started and not self.halted and self.sent_ns == self.robot.t_ns:
            self.diagnostics.count(RESENT)
            self._publish_state(self.robot.t_ns)
        self.sent_ns = self.robot.t_ns

    def _on_timer(self) -> None:
        target = self.get_clock().now().nanoseconds - self.t0_ns
        if target < 0:
            return self._publish_state(self.robot.t_ns)
        v, w, timed_out = self.cmd.command(self.get_clock().now().nanoseconds)
        if timed_out:
            self.diagnostics.count(TIMEOUTS)
            self.get_logger().warn('cmd_vel timed out: braking to zero', throttle_duration_sec=WARN_PERIOD)
        n_sub = self.robot.steps_to(target)
        if n_sub > 0:
            self._integrate(v, w, n_sub)
        else:
            self._publish_state(self.robot.t_ns)
        self.finished = self.finished or self.robot.over or self._at_goal()  # goal logged once

    def _publish_state(self, t_ns: int) -> None:
        """/odom (and /tf, and /clock in lockstep) of what the odometry reports at t_ns."""
        self.topics.state(t_ns + self.t0_ns, *self.robot.odometry(t_ns))


def main(argv=None):
    raise SystemExit(run_node(PlantNode, argv))


if __name__ == '__main__':
    main()

"""controller_node: /tracking_error + /reference (feed-forward) -> /cmd_vel.

Control law ``controller.name``: fosmc (21)-(24), hptc (25)-(26) or kanayama; ``cmd_vel`` is
geometry_msgs/TwistStamped (ros2_control diff_drive_controller, Jazzy) or Twist
(``ros.cmd_vel_stamped: false``).  Every command passes the core's safe-command limits
(``limits.*`` and the latest Nav2 SpeedLimit on ``speed_limit``, :mod:`.speed_limit`);
SIGINT/SIGTERM publish a final zero.  realtime: a command as each fresh tracking error arrives
(the least latency), inputs gated (:class:`.inputs.InputPolicy`); while they are stale a
watchdog sends zero for at most ``ros.stale_zero_duration`` (:mod:`.command_clock`).  lockstep:
each step's stamp is answered once, with one computation (:class:`.lockstep_steps.StepAnswers`).
The gains, boundary layers, lambdas, singularity floor and limits can change at run time (from
the next sample on).  HPTC's time t is the reference's own: since the stamp of t = 0 of the
latched ``/reference_plan`` (see reference_node), or, for a /reference stream without a plan,
since its first message.
"""
import time

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import Float64MultiArray

from diffbot_interception.core.controllers import pack_controller, pack_limits, safe_command
from diffbot_interception.core.timebase import seconds
from diffbot_interception.nodes.command_clock import CommandClock
from diffbot_interception.nodes.diagnostics import ERROR, WARN
from diffbot_interception.nodes.inputs import InputPolicy, all_finite, input_qos, qos_overrides
from diffbot_interception.nodes.lockstep_steps import StepAnswers
from diffbot_interception.nodes.managed import ManagedNode
from diffbot_interception.nodes.process import run_node
from diffbot_interception.nodes.speed_limit import SpeedLimitInput
from diffbot_interception.nodes.topics import DATA_QOS, LATCHED_QOS, WARN_PERIOD
from diffbot_interception.wire import cdr
from diffbot_interception.wire.messages import plan_of, posture, stamp_ns, twist_of

#: the controller's events counted for /diagnostics
REJECTED, STALE, GUARDS, SATURATED, NONFINITE = EVENTS = (
    'rejected inputs', 'stale-input zero commands', 'guard activations', 'saturated commands',
    'non-finite commands')


class ControllerNode(ManagedNode):  # realtime: a lifecycle node (README "With Nav2")
    SECTIONS = ('scenario', 'strategy', 'controller', 'fosmc', 'hptc', 'kanayama', 'rpp', 'graceful',
                'mppi', 'limits')
    LIVE = ('fosmc', 'hptc', 'kanayama', 'limits')
    HELD = {'prev': (0.0, 0.0)}   # what cleanup forgets, besides the inputs

    def __init__(self, node_name: str = 'controller', **kwargs):
        super().__init__(node_name, **kwargs)
        self.cp, self.lp = pack_controller(self.cfg), pack_limits(self.cfg.limits)
        self.stamped, self.lockstep = self.cfg.ros.cmd_vel_stamped, self.cfg.ros.mode == 'lockstep'
        qos, over = input_qos(self.lockstep), qos_overrides()
        self.pub = self.publisher(TwistStamped if self.stamped else Twist, 'cmd_vel', DATA_QOS,
                                  qos_overriding_options=over)
        self.subscription(PoseStamped, 'tracking_error', self._on_error, qos, qos_overriding_options=over)
        self.subscription(Odometry, 'reference', self._on_reference, qos, qos_overriding_options=over)
        self.create_subscription(Float64MultiArray, 'reference_plan', self._on_plan, LATCHED_QOS)
        self.epoch_ns = None  # the reference's t = 0 [ns]
        self.inputs = InputPolicy(self, ('error', 'reference'), 'error', self._on_sample)
        self.speed_limit = SpeedLimitInput(self)  # Nav2's speed filter, from the next sample
        self.steps = StepAnswers(self.stamped, 1 + self.cfg.ros.wait_for_subscribers)  # lockstep: by stamp
        self.prev = (0.0, 0.0)
        self.rejected_pairs = 0  # lockstep: non-finite samples answered with zero
        self.dt = self.cfg.scenario.dt_control
        # load the compiled kernels (control law, limits) now, not on the first real sample
        safe_command(0.0, (0.1, 0.1, 0.1), (1.0, 0.0), (0.0, 0.0), self.dt, self.cp, self.lp)
        self.cmd_clock = CommandClock(self, self._stale_zero)  # realtime: its watchdog too

    def pack(self, cfg) -> dict:
        return {'cp': pack_controller(cfg), 'lp': pack_limits(cfg.limits)}

    def diagnose(self, d) -> tuple:
        """WARN on rejected or stale inputs, guard activations and saturated commands of
        the last period; ERROR on a non-finite command of the control law."""
        d.set(REJECTED, self.inputs.rejected + self.rejected_pairs)
        checks = [(ERROR if key == NONFINITE else WARN, f'{key}: {d.delta(key)}')
                  for key in EVENTS if d.delta(key)]
        return checks, {key: d.total(key) for key in EVENTS}

    def _on_plan(self, msg: Float64MultiArray) -> None:
        plan = plan_of(msg)
        if plan is not None:
            self.epoch_ns = plan[1]

    def _reference_time(self, t_ns: int) -> float:
        """Scenario time t [s] of the reference (HPTC's time), see the module docstring."""
        return seconds(t_ns - (self.epoch_ns or 0))

    def _on_error(self, msg: PoseStamped) -> None:
        self.inputs.offer('error', stamp_ns(msg.header.stamp), posture(msg))

    def _on_reference(self, msg: Odometry) -> None:
        t_ns = stamp_ns(msg.header.stamp)
        if self.epoch_ns is None:  # no plan (yet): the stream's first stamp is its t = 0
            self.epoch_ns = t_ns
        self.inputs.offer('reference', t_ns, twist_of(msg.twist.twist))

    def _on_sample(self, t_ns, pair) -> None:
        """A (tracking error, reference) of stamp ``t_ns``: lockstep answers its step,
        realtime commands now."""
        if self.lockstep:
            self._answer_step(t_ns, pair)
            return
        self.live.apply(t_ns)
        v, w = self.command(self._reference_time(t_ns), pair[0], pair[1],
                            self.cmd_clock.elapsed(self.dt, self.cfg.ros.input_timeout))
        self.publish(self.get_clock().now().nanoseconds, v, w)

    def _answer_step(self, t_ns, pair) -> None:
        """lockstep: answer the step ``t_ns`` once (:class:`.lockstep_steps.StepAnswers`)."""
        answer = self.steps.answer(t_ns, lambda: self._step_command(t_ns, *pair))
        if answer is not None:
            self.publish(t_ns, *answer)
            self.steps.keep(t_ns, *answer, self.pub.get_subscription_count())

    def _step_command(self, t_ns, err, ref) -> tuple:
        """lockstep: the command of a new step; a non-finite input gets zero."""
        self.live.apply(t_ns)
        if all_finite(*err, *ref):
            return self.command(self._reference_time(t_ns), err, ref, self.dt)
        self.rejected_pairs += 1
        self.get_logger().warn('non-finite input: zero command', throttle_duration_sec=WARN_PERIOD)
        return 0.0, 0.0

    def _stale_zero(self) -> None:
        """realtime: the watchdog's zero while the inputs are stale (:mod:`.command_clock`)."""
        self.diagnostics.count(STALE)
        self.prev = (0.0, 0.0)
        self.publish(self.get_clock().now().nanoseconds, 0.0, 0.0)

    def command(self, t, err, ref, dt):
        """The limited command (v [m/s], w [rad/s]) at scenario time t [s]; dt [s] since the last."""
        self.speed_limit.apply(self.lp)
        v, w, *events = safe_command(t, err, ref, self.prev, dt, self.cp, self.lp)
        for key, happened in zip((GUARDS, NONFINITE, SATURATED), events):
            if happened:
                self.diagnostics.count(key)
        if events[1]:
            self.get_logger().warn('control law gave a non-finite command: zero sent',
                                   throttle_duration_sec=WARN_PERIOD)
        self.prev = (v, w)
        self.cmd_clock.commanded()
        return v, w

    def publish(self, t_ns: int, v: float, w: float) -> None:
        data = cdr.twist(v, w, t_ns, self.cfg.ros.base_frame) if self.stamped else cdr.twist(v, w)
        self.pub.publish(data, stamp_ns=t_ns)
        self.cmd_clock.sent()

    def stop_outputs(self) -> None:
        """One zero command (deactivate, shutdown: :mod:`.managed`; the process's stop)."""
        self.prev = (0.0, 0.0)
        self.publish(self.get_clock().now().nanoseconds, 0.0, 0.0)

    def before_stop(self) -> None:
        """Final zero command so a real robot stops now, not after its driver's timeout."""
        self.stop_outputs()
        time.sleep(0.1)  # let the reliable writer deliver it before the node goes
        rejected = self.inputs.rejected + self.rejected_pairs
        self.get_logger().info(f'final zero command sent; guard activations '
                               f'{self.diagnostics.total(GUARDS)}, rejected inputs {rejected}')


def main(argv=None):
    raise SystemExit(run_node(ControllerNode, argv))


if __name__ == '__main__':
    main()

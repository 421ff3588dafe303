"""controller_node: /tracking_error + /reference (feed-forward) -> /cmd_vel.

Control law ``controller.name``: fosmc (21)-(24), hptc (25)-(26) or kanayama.
``cmd_vel`` is geometry_msgs/TwistStamped (ros2_control diff_drive_controller, Jazzy)
or Twist (``ros.cmd_vel_stamped: false``).  Every command passes the core's safe-command
limits (``limits.*`` and the latest Nav2 SpeedLimit on ``speed_limit``, :mod:`.speed_limit`);
SIGINT/SIGTERM publish a final zero.
realtime: a command is computed as each fresh tracking error arrives (the least
latency); the acceleration limits use the measured time since the previous command
(at most ``ros.input_timeout``).  Inputs are gated (:class:`.inputs.InputPolicy`); while
they are stale (steady clock; /clock with ``use_sim_time``) a watchdog sends zero at
most at 20 Hz for at most ``ros.stale_zero_duration``, then nothing until fresh inputs return (as twist_mux and
Nav2 do), so that teleop can take over.
lockstep: each step's stamp is answered once, with one computation; a re-sent step
gets the same answer again if TwistStamped (the plant tells steps apart by stamp), or
if Twist only while the answer may not have reached the plant (a Twist has no stamp:
a repeat would be taken for the next step's command).
The gains, boundary layers, lambdas, singularity floor and limits can change at run time
(from the next sample on).  HPTC's time t is the reference's own: since the stamp of t = 0
of the latched ``/reference_plan`` (see reference_node), or, for a /reference stream
without a plan, since its first message.
"""
import time

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from std_msgs.msg import Float64MultiArray

from diffbot_interception.core.controllers import GAIN_V, GAIN_W, control, limit_command, pack_controller, pack_limits
from diffbot_interception.core.timebase import seconds
from diffbot_interception.nodes.base import ConfiguredNode
from diffbot_interception.nodes.diagnostics import ERROR, WARN
from diffbot_interception.nodes.inputs import InputPolicy, all_finite, input_qos, qos_overrides, uses_sim_time
from diffbot_interception.nodes.process import run_node
from diffbot_interception.nodes.speed_limit import SpeedLimitInput
from diffbot_interception.nodes.topics import DATA_QOS, LATCHED_QOS, WARN_PERIOD
from diffbot_interception.wire import cdr
from diffbot_interception.wire.messages import plan_of, posture, stamp_ns, twist_of

#: the controller's events counted for /diagnostics
REJECTED, STALE, GUARDS, SATURATED, NONFINITE = EVENTS = (
    'rejected inputs', 'stale-input zero commands', 'guard activations', 'saturated commands',
    'non-finite commands')
SATURATION_TOL = 1e-9  # relative change of the command that counts as a limit acting

STALE_PERIOD = 0.05  # [s] watchdog period at least: zero at most at 20 Hz
ANSWERS_KEPT = 16  # lockstep: answered steps remembered for re-sends


class ControllerNode(ConfiguredNode):
    SECTIONS = ('scenario', 'strategy', 'controller', 'fosmc', 'hptc', 'kanayama', 'limits')
    LIVE = ('fosmc', 'hptc', 'kanayama', 'limits')

    def __init__(self, node_name: str = 'controller', **kwargs):
        super().__init__(node_name, **kwargs)
        self.cp, self.lp = pack_controller(self.cfg), pack_limits(self.cfg.limits)
        self.stamped, self.lockstep = self.cfg.ros.cmd_vel_stamped, self.cfg.ros.mode == 'lockstep'
        qos = input_qos(self.lockstep)
        self.pub = self.publisher(TwistStamped if self.stamped else Twist, 'cmd_vel', DATA_QOS,
                                  qos_overriding_options=qos_overrides())
        self.subscription(PoseStamped, 'tracking_error', self._on_error, qos,
                          qos_overriding_options=qos_overrides())
        self.subscription(Odometry, 'reference', self._on_reference, qos,
                          qos_overriding_options=qos_overrides())
        self.create_subscription(Float64MultiArray, 'reference_plan', self._on_plan, LATCHED_QOS)
        self.epoch_ns = None  # the reference's t = 0 [ns]
        self.inputs = InputPolicy(self, ('error', 'reference'), 'error', self._on_sample)
        self.speed_limit = SpeedLimitInput(self)  # Nav2's speed filter, from the next sample
        self.answers, self.answered_ns = {}, -1  # lockstep: stamp -> (v, w, delivered)
        self.readers = 1 + self.cfg.ros.wait_for_subscribers  # the plant (and a recorder)
        self.prev = (0.0, 0.0)
        self.sent_at = self.stale_since = None  # times [s] of self.age_clock.monotonic
        self.rejected_pairs = 0  # lockstep: non-finite samples answered with zero
        self.dt = self.cfg.scenario.dt_control
        control(0.0, 0.1, 0.1, 0.1, 1.0, 0.0, self.cp)  # load the compiled kernels now, not
        limit_command(0.0, 0.0, 0.0, 0.0, self.dt, self.lp)  # on the first real sample
        self.age_clock = self.inputs.clock  # ages: steady, or /clock with use_sim_time
        if not self.lockstep:  # the watchdog on the clock the ages run on
            self.create_timer(max(self.dt, STALE_PERIOD), self._on_timer, clock=None if
                              uses_sim_time(self) else Clock(clock_type=ClockType.STEADY_TIME))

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
        v, w = self.command(self._reference_time(t_ns), pair[0], pair[1], self._elapsed())
        self.publish(self.get_clock().now().nanoseconds, v, w)

    def _answer_step(self, t_ns, pair) -> None:
        """lockstep: answer the step ``t_ns`` once (see the module docstring)."""
        if t_ns in self.answers:
            v, w, delivered = self.answers[t_ns]
            if self.stamped or not delivered:
                self._answer(t_ns, v, w)
            return
        if t_ns < self.answered_ns:
            return  # a step re-sent after the plant moved on: it has its command
        err, ref = pair
        self.live.apply(t_ns)
        if all_finite(*err, *ref):
            v, w = self.command(self._reference_time(t_ns), err, ref, self.dt)
        else:
            self.rejected_pairs += 1
            self.get_logger().warn('non-finite input: zero command',
                                   throttle_duration_sec=WARN_PERIOD)
            v = w = 0.0
        self.answered_ns = t_ns
        self._answer(t_ns, v, w)

    def _answer(self, t_ns, v, w) -> None:
        self.publish(t_ns, v, w)
        self.answers[t_ns] = (v, w, self.pub.get_subscription_count() >= self.readers)
        while len(self.answers) > ANSWERS_KEPT:
            self.answers.pop(next(iter(self.answers)))

    def _elapsed(self) -> float:
        """realtime: seconds [s] since the previous command, at most ros.input_timeout."""
        if self.sent_at is None:
            return self.dt
        return min(self.age_clock.monotonic() - self.sent_at, self.cfg.ros.input_timeout)

    def _on_timer(self) -> None:
        """Watchdog: zero while the inputs are stale, for at most ros.stale_zero_duration."""
        if self.inputs.fresh():
            return
        now, limit = self.age_clock.monotonic(), self.cfg.ros.stale_zero_duration
        if self.stale_since is None:
            self.stale_since = now
        if now - self.stale_since > limit:
            return  # silent until fresh inputs return: another source may drive
        if self.inputs.latest('error') is not None:
            self.get_logger().warn(f'inputs older than {self.cfg.ros.input_timeout} s: zero '
                                   f'command (for at most {limit:g} s)',
                                   throttle_duration_sec=WARN_PERIOD)
        self.diagnostics.count(STALE)
        self.prev = (0.0, 0.0)
        self.publish(self.get_clock().now().nanoseconds, 0.0, 0.0)

    def command(self, t, err, ref, dt):
        """The limited command (v [m/s], w [rad/s]) at scenario time t [s]; dt [s] since the last."""
        v0, w0, guarded = control(t, err[0], err[1], err[2], ref[0], ref[1], self.cp)
        self.speed_limit.apply(self.lp)
        v, w, nonfinite = limit_command(v0, w0, self.prev[0], self.prev[1], dt, self.lp)
        if guarded:
            self.diagnostics.count(GUARDS)
        if nonfinite:
            self.diagnostics.count(NONFINITE)
        elif abs(v - v0 / self.lp[GAIN_V]) + abs(w - w0 / self.lp[GAIN_W]) > \
                SATURATION_TOL * (1.0 + abs(v0) + abs(w0)):  # gain compensation is no limit
            self.diagnostics.count(SATURATED)  # a limit acted (not the rate limit's round-off)
        if nonfinite:
            self.get_logger().warn('control law gave a non-finite command: zero sent',
                                   throttle_duration_sec=WARN_PERIOD)
        self.prev, self.stale_since = (v, w), None
        return v, w

    def publish(self, t_ns: int, v: float, w: float) -> None:
        data = cdr.twist(v, w, t_ns, self.cfg.ros.base_frame) if self.stamped else cdr.twist(v, w)
        self.pub.publish(data, stamp_ns=t_ns)
        self.sent_at = self.age_clock.monotonic()

    def before_stop(self) -> None:
        """Final zero command so a real robot stops now, not after its driver's timeout."""
        self.publish(self.get_clock().now().nanoseconds, 0.0, 0.0)
        time.sleep(0.1)  # let the reliable writer deliver it before the node goes
        rejected = self.inputs.rejected + self.rejected_pairs
        self.get_logger().info(f'final zero command sent; guard activations '
                               f'{self.diagnostics.total(GUARDS)}, rejected inputs {rejected}')


def main(argv=None):
    raise SystemExit(run_node(ControllerNode, argv))


if __name__ == '__main__':
    main()

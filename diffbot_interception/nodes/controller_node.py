"""controller_node: the command on /cmd_vel, from a tracking law or a path follower.

``controller.name``: a trajectory-tracking law, fosmc (21)-(24), hptc (25)-(26) or kanayama,
from /tracking_error + /reference (feed-forward) (:mod:`.tracking_input`; the strategy applies),
or one of Nav2's path followers, rpp, graceful or mppi, from /odom and the latched
/reference_plan laid out as a path (:mod:`.follower`; no strategy).  ``cmd_vel`` is
geometry_msgs/TwistStamped (ros2_control diff_drive_controller, Jazzy) or Twist
(``ros.cmd_vel_stamped: false``).  Every command passes the core's safe-command limits
(``limits.*`` and the latest Nav2 SpeedLimit on ``speed_limit``, :mod:`.speed_limit`);
SIGINT/SIGTERM publish a final zero.  realtime: a command as each fresh sample arrives
(the least latency), inputs gated (:class:`.inputs.InputPolicy`); while they are stale a
watchdog sends zero for at most ``ros.stale_zero_duration`` (:mod:`.command_clock`).  lockstep:
each step's stamp is answered once, with one computation (:class:`.lockstep_steps.StepAnswers`);
a non-finite input gets zero.  The gains, boundary layers, lambdas, singularity floor and
limits can change at run time (from the next sample on).
"""
import time

from geometry_msgs.msg import Twist, TwistStamped
from std_msgs.msg import Float64MultiArray

from diffbot_interception.core.controllers import pack_controller, pack_limits
from diffbot_interception.core.spec import FOLLOWERS
from diffbot_interception.nodes.command_clock import CommandClock
from diffbot_interception.nodes.diagnostics import ERROR, WARN
from diffbot_interception.nodes.follower import FollowerInput
from diffbot_interception.nodes.inputs import all_finite, qos_overrides
from diffbot_interception.nodes.lockstep_steps import StepAnswers
from diffbot_interception.nodes.managed import ManagedNode
from diffbot_interception.nodes.process import run_node
from diffbot_interception.nodes.speed_limit import SpeedLimitInput
from diffbot_interception.nodes.topics import DATA_QOS, LATCHED_QOS, WARN_PERIOD
from diffbot_interception.nodes.tracking_input import TrackingInput
from diffbot_interception.wire import cdr
from diffbot_interception.wire.messages import plan_of_cdr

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
        for attribute, vector in self.pack(self.cfg).items():  # cp (a tracking law's), lp
            setattr(self, attribute, vector)
        self.stamped, self.lockstep = self.cfg.ros.cmd_vel_stamped, self.cfg.ros.mode == 'lockstep'
        self.pub = self.publisher(TwistStamped if self.stamped else Twist, 'cmd_vel', DATA_QOS,
                                  qos_overriding_options=qos_overrides())
        follower = self.cfg.controller.name in FOLLOWERS
        self.law = (FollowerInput if follower else TrackingInput)(self, self._on_sample)
        self.inputs = self.law.inputs
        self.create_subscription(Float64MultiArray, 'reference_plan', self._on_plan, LATCHED_QOS,
                                 raw=True)  # CDR bytes: wire.messages.plan_of_cdr
        self.speed_limit = SpeedLimitInput(self)  # Nav2's speed filter, from the next sample
        self.steps = StepAnswers(self.stamped, 1 + self.cfg.ros.wait_for_subscribers)  # lockstep: by stamp
        self.prev = (0.0, 0.0)
        self.rejected_pairs = 0  # lockstep: non-finite samples answered with zero
        self.dt = self.cfg.scenario.dt_control
        self.cmd_clock = CommandClock(self, self._stale_zero)  # realtime: its watchdog too

    def pack(self, cfg) -> dict:
        law = {} if cfg.controller.name in FOLLOWERS else {'cp': pack_controller(cfg)}
        return {**law, 'lp': pack_limits(cfg.limits)}

    def diagnose(self, d) -> tuple:
        """WARN on rejected or stale inputs, guard activations, saturated commands (and a
        follower's no-valid-control commands) of the last period; ERROR on a non-finite
        command of the control law."""
        d.set(REJECTED, self.inputs.rejected + self.rejected_pairs)
        keys = EVENTS + self.law.events
        checks = [(ERROR if key == NONFINITE else WARN, f'{key}: {d.delta(key)}')
                  for key in keys if d.delta(key)]
        return checks, {**{key: d.total(key) for key in keys}, **self.law.values()}

    def _on_plan(self, msg: bytes) -> None:
        plan = plan_of_cdr(msg)
        if plan is not None:
            self.law.on_plan(*plan)

    def _on_sample(self, t_ns, sample) -> None:
        """A sample of stamp ``t_ns`` ((tracking error, reference), or a follower's (odom,)):
        lockstep answers its step, realtime commands now."""
        if self.lockstep:
            answer = self.steps.answer(t_ns, lambda: self._step_command(t_ns, sample))
            if answer is not None:  # once per step (:class:`.lockstep_steps.StepAnswers`)
                self.publish(t_ns, *answer)
                self.steps.keep(t_ns, *answer, self.pub.get_subscription_count())
            return
        self.live.apply(t_ns)
        vw = self.command(t_ns, sample, self.cmd_clock.elapsed(self.dt, self.cfg.ros.input_timeout))
        if vw is not None:
            self.publish(self.get_clock().now().nanoseconds, *vw)

    def _step_command(self, t_ns, sample):
        """lockstep: the command of a new step; a non-finite input gets zero."""
        self.live.apply(t_ns)
        if all_finite(*(x for values in sample for x in values)):
            return self.command(t_ns, sample, self.dt)
        self.rejected_pairs += 1
        self.get_logger().warn('non-finite input: zero command', throttle_duration_sec=WARN_PERIOD)
        return 0.0, 0.0

    def _stale_zero(self) -> None:
        """realtime: the watchdog's zero while the inputs are stale (:mod:`.command_clock`);
        before t = 0 it is the start-up delay's hold, not counted as stale."""
        if not self.diagnostics.waiting():
            self.diagnostics.count(STALE)
        self.prev = (0.0, 0.0)
        self.publish(self.get_clock().now().nanoseconds, 0.0, 0.0)

    def command(self, t_ns, sample, dt):
        """The limited command (v [m/s], w [rad/s]) of the sample of stamp ``t_ns`` [ns]; dt [s]
        since the last; None: none (a follower without a path yet)."""
        if not self.law.ready:
            return None
        self.speed_limit.apply(self.lp)
        v, w, *events = self.law.command(t_ns, sample, self.prev, dt, self.lp)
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

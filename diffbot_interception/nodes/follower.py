"""The controller node's path follower (``controller.name``: rpp, graceful or mppi; issue 24).

A path follower needs the robot's pose and the path, not the tracking error: with one, the
controller node subscribes to ``/odom`` (nav_msgs/Odometry: pose, v, w) instead of
``/tracking_error`` and ``/reference``, and the strategy (``strategy.*``) does not apply.
The path is the reference's: the latched ``/reference_plan`` laid out as poses by
:func:`..core.followers.plan_path.plan_path` (a built-in curve over ``scenario.duration``, a
timed path over its own span); a new plan (a replan of a standing controller) resets the
follower's state, a plan latched again with only a moved epoch (time scaling) does not.
Until the first plan there is no command (lockstep: the step waits for it, the plant sends
it again).

Each command goes through the same limits as a tracking law's
(:func:`..core.controllers.limit_command`: gain compensation, ``limits.*``, Nav2's
speed limit) and the same input manners (:class:`.inputs.InputPolicy` on the one input
``odom``: realtime, a command per fresh /odom, a non-finite, future-dated or out-of-order one
refused, the stale-input watchdog; lockstep, each step's stamp answered once from that
step's /odom, a non-finite one with zero).  GOAL_REACHED and NO_VALID_CONTROL give zero
(through the limits, so the robot brakes as it would from a law's zero).  The follower's
status (following, rotating, goal reached, no valid control) is logged when it changes and
shown on /diagnostics (``follower status``, and a WARN count of no-valid-control commands); a
managed node's cleanup restarts the follower on its path.
MPPI: :data:`..core.followers.follower.MPPI_SEED`, the control period the time since the last
command (lockstep: ``scenario.dt_control``).
"""
from __future__ import annotations

from nav_msgs.msg import Odometry

from diffbot_interception.core.controllers import limit_command, saturated
from diffbot_interception.core.followers.follower import STATUS, Follower
from diffbot_interception.core.followers.from_config import follower_params
from diffbot_interception.core.followers.path_follow import NO_VALID_CONTROL
from diffbot_interception.core.followers.plan_path import load_plan_path, plan_path, same_plan
from diffbot_interception.core.timebase import Timing, seconds
from diffbot_interception.nodes.inputs import InputPolicy, input_qos, qos_overrides
from diffbot_interception.nodes.topics import WARN_PERIOD
from diffbot_interception.wire.messages import pose_twist, stamp_ns

NO_CONTROL = 'no-valid-control commands'  #: counted for /diagnostics


class FollowerInput:
    """The follower of ``node.cfg.controller.name`` in the controller ``node``: its /odom
    input (``self.inputs``, handing ``on_sample(t_ns, (odom,))`` on), its path and status."""

    def __init__(self, node, on_sample):
        cfg, self.node = node.cfg, node
        # MPPI's noise seeded by sensing.seed and the curve laid out over the run's samples,
        # as the simulator does them (core.simulate): lockstep equals it
        self.law = Follower(cfg.controller.name, follower_params(cfg), seed=cfg.sensing.seed)
        self.duration = seconds(Timing.of(cfg.scenario).end_ns)
        self.tp, self.status = None, None
        self.law.load()  # compile now, not on the first sample, and before the plant hears
        load_plan_path()  # us on /odom (its lockstep start gate waits for that subscriber)
        node.subscription(Odometry, 'odom', self._on_odom, input_qos(cfg.ros.mode == 'lockstep'),
                          qos_overriding_options=qos_overrides())
        self.inputs = OdomInput(self, node, ('odom',), 'odom', on_sample)
        node.get_logger().info(f'path follower {self.law.name}: /odom and /reference_plan in, '
                               f'no strategy (strategy.* unused)')

    def _on_odom(self, msg) -> None:
        self.inputs.offer('odom', stamp_ns(msg.header.stamp), pose_twist(msg))

    events = (NO_CONTROL,)  #: its own /diagnostics counters

    def on_plan(self, tp, epoch_ns: int = 0) -> None:
        """A /reference_plan: a new trajectory gives a new path and a fresh follower state."""
        if same_plan(tp, self.tp):
            return
        try:
            path = plan_path(tp, self.duration)
        except ValueError as exc:
            self.node.get_logger().error(f'/reference_plan refused: {exc}')
            return
        first, self.tp = self.tp is None, tp
        self.law.set_path(path)
        self.node.get_logger().info(f'{"path" if first else "new path (state reset)"}: '
                                    f'{path.shape[0]} poses, end ({path[-1, 0]:.3f}, {path[-1, 1]:.3f}) m')

    @property
    def ready(self) -> bool:
        """True once there is a path (before it: no command, said in the log)."""
        if self.law.path is None:
            self.node.get_logger().warn('no path yet (waiting for /reference_plan): no command',
                                        throttle_duration_sec=WARN_PERIOD)
        return self.law.path is not None

    def restart(self) -> None:
        """The follower from a fresh state on its path (a managed node's cleanup)."""
        if self.law.path is not None:
            self.law.set_path(self.law.path)
        self.status = None

    def command(self, t_ns, sample, prev, dt, lp) -> tuple:
        """(v [m/s], w [rad/s], guarded (False), nonfinite, saturated), as
        :func:`..core.controllers.safe_command`'s, from odom (x, y, theta, v, w) through
        the limits ``lp`` after the command ``prev`` (v, w), dt [s] since it; ``sample`` is
        (odom,) of stamp ``t_ns`` [ns]."""
        v0, w0, status = self.law.step(*sample[0], dt)
        self._status(status)
        v, w, nonfinite = limit_command(v0, w0, prev[0], prev[1], dt, lp)
        return v, w, False, bool(nonfinite), not nonfinite and saturated(v0, w0, v, w, lp)

    def _status(self, status: int) -> None:
        if status == NO_VALID_CONTROL:
            self.node.diagnostics.count(NO_CONTROL)
        if status != self.status:
            log = self.node.get_logger()
            text = f'follower {self.law.name}: {STATUS[status]}'
            if status == NO_VALID_CONTROL:
                log.warn(text + ' (zero command)', throttle_duration_sec=WARN_PERIOD)
            else:
                log.info(text)
            self.status = status

    def values(self) -> dict:
        """/diagnostics values: the status and the path's size."""
        waiting = 'waiting for /reference_plan' if self.law.path is None else 'waiting for /odom'
        return {'follower status': STATUS.get(self.status, waiting),
                'path poses': 0 if self.law.path is None else self.law.path.shape[0]}



class OdomInput(InputPolicy):
    """The follower's one input, /odom; forgetting it (cleanup, :mod:`.managed`) also
    restarts the follower on its path (the robot may be elsewhere when it is activated again)."""

    def __init__(self, follower: FollowerInput, *args):
        super().__init__(*args)
        self.follower = follower

    def clear(self) -> None:
        super().clear()
        self.follower.restart()

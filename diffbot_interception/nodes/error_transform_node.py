"""error_transform_node: /odom + /reference -> /tracking_error, section 3.1.

Publishes geometry_msgs/PoseStamped in ``base_link``: position (x_e, y_e), yaw theta_e
of the strategy ``strategy.name``.  lockstep: pairs /odom and /reference of the same
stamp.  realtime: on each /odom, the latest fresh /reference (younger than
``ros.input_timeout`` on a steady clock) advanced to the odom stamp along its own twist
(the exact arc of eq. 1); best-effort subscriptions hear reliable and best-effort
publishers alike, and an input stamped beyond ``ros.stamp_tolerance`` ahead is dropped
(:mod:`.inputs`).  ``/markers``: what the strategy aims at (p_vr, theta_d) and the robot's
footprint (:class:`.viz.AimMarkers`).  ``strategy.horizon`` can change at run time.
``strategy.prediction: trajectory`` takes the future p_r(t + T_h) from the reference source's
latched ``/reference_plan``, never from this node's own parameters; without a plan, along the
tangent, with one warning; lockstep waits up to :data:`..core.plan_prediction.PLAN_WAIT`
for the plan before it falls back (:class:`..core.plan_prediction.PlanPrediction`).
"""
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from std_msgs.msg import Float64MultiArray

from diffbot_interception.core.plan_prediction import PlanPrediction
from diffbot_interception.core.timebase import seconds
from diffbot_interception.core.trajectories import unicycle_arc
from diffbot_interception.core.transform import PREDICTION, T_H, TANGENT, pack_strategy, tracking_error_aim
from diffbot_interception.nodes.diagnostics import WARN
from diffbot_interception.nodes.inputs import STALE, InputGate, InputPolicy, all_finite, input_qos, qos_overrides
from diffbot_interception.nodes.managed import ManagedNode
from diffbot_interception.nodes.process import run_node
from diffbot_interception.nodes.topics import DATA_QOS, LATCHED_QOS, WARN_PERIOD
from diffbot_interception.nodes.viz import AimMarkers
from diffbot_interception.wire import cdr
from diffbot_interception.wire.messages import plan_of_cdr, pose_twist, stamp_ns


class ErrorTransformNode(ManagedNode):  # realtime: a lifecycle node (README "With Nav2")
    SECTIONS = ('scenario', 'strategy')
    LIVE = ('strategy',)

    def __init__(self, node_name: str = 'error_transform', **kwargs):
        super().__init__(node_name, **kwargs)
        self.sp = pack_strategy(self.cfg.strategy)
        self.pub = self.publisher(PoseStamped, 'tracking_error', DATA_QOS)
        self.markers = AimMarkers(self)
        self.lockstep = self.cfg.ros.mode == 'lockstep'
        qos = input_qos(self.lockstep)
        self.subscription(Odometry, 'odom', self._on_odom, qos,
                          qos_overriding_options=qos_overrides())
        self.subscription(Odometry, 'reference', self._on_reference, qos,
                          qos_overriding_options=qos_overrides())
        self.create_subscription(Float64MultiArray, 'reference_plan', self._on_plan, LATCHED_QOS,
                                 raw=True)  # CDR bytes: wire.messages.plan_of_cdr
        self.inputs = InputPolicy(self, ('odom', 'reference'), 'odom', self._on_sample,
                                  gates=self._gates())
        self.plan = PlanPrediction(self.sp, self.t0_ns, self.lockstep)  # no plan yet
        if self.lockstep and self.plan.needs_plan:  # a held step is answered when the wait ends
            self._plan_wait = self.create_timer(0.1, self._on_plan_wait,
                                                clock=Clock(clock_type=ClockType.STEADY_TIME))
        tracking_error_aim(self.sp, self.plan.tp, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0)  # load kernels
        unicycle_arc(0.0, 0.0, 0.0, 1.0, 1.0, 0.01)

    def _gates(self) -> dict:
        """realtime: odometry triggers (no order check: a driver's restart may reset its
        stamps); the latest newer reference is advanced to each odometry stamp.  Both are
        checked for finite values here first, with counts of their own."""
        return {k: InputGate(k, self, order=order, finite=False,
                             future_warning=f'future-dated /{k} dropped (beyond ros.stamp_tolerance)')
                for k, order in (('odom', None), ('reference', 'newer'))}

    def pack(self, cfg) -> dict:
        sp = pack_strategy(cfg.strategy)
        sp[PREDICTION] = self.sp[PREDICTION]  # a fallback to the tangent (no plan) stays
        return {'sp': sp}

    def diagnose(self, d) -> tuple:
        checks = [(WARN, f'{d.delta(k)} {k} dropped') for k in ('non-finite /odom',
                  'non-finite /reference', 'stale /reference') if d.delta(k)]
        values = {k: d.total(k) for k in ('non-finite /odom', 'non-finite /reference',
                                         'stale /reference')}
        values['T_h [s]'] = self.sp[T_H]
        return checks, values

    def _on_plan(self, msg: bytes) -> None:
        plan = plan_of_cdr(msg)
        if plan is None:
            self.get_logger().warn('/reference_plan not in our layout: ignored',
                                   throttle_duration_sec=WARN_PERIOD)
            return
        if self.plan.take(self.sp, *plan):  # a fallback to the tangent ends here
            self.get_logger().info('strategy.prediction trajectory: the future of /reference_plan')
        for t_ns, pair in self.plan.release():
            self.publish(t_ns, *pair)

    def _on_reference(self, msg: Odometry) -> None:
        t_ns, ref = stamp_ns(msg.header.stamp), pose_twist(msg)
        if not all_finite(*ref):
            self.diagnostics.count('non-finite /reference')
            self.get_logger().warn('non-finite /reference dropped',
                                   throttle_duration_sec=WARN_PERIOD)
            return
        self.inputs.offer('reference', t_ns, ref)

    def _on_odom(self, msg: Odometry) -> None:
        t_ns, odom = stamp_ns(msg.header.stamp), pose_twist(msg)
        if not all_finite(*odom[:3]):
            self.diagnostics.count('non-finite /odom')
            self.get_logger().warn('non-finite /odom dropped', throttle_duration_sec=WARN_PERIOD)
            return
        status = self.inputs.offer('odom', t_ns, odom)
        if status == STALE and self.inputs.latest('reference') is not None:
            self.diagnostics.count('stale /reference')
            self.get_logger().warn('/reference is stale: no tracking error published',
                                   throttle_duration_sec=WARN_PERIOD)

    def _on_sample(self, t_ns, pair) -> None:
        """(odometry, reference) of stamp ``t_ns``.  lockstep: both of that stamp (held
        while trajectory prediction waits for the plan); realtime: the latest reference,
        advanced along its own twist to the odometry's stamp."""
        if not self.lockstep:
            r_ns = self.inputs.gates['reference'].stamp_ns
            x_r, y_r, th_r, v_r, w_r = pair[1]
            x_r, y_r, th_r = unicycle_arc(x_r, y_r, th_r, v_r, w_r, seconds(t_ns - r_ns))
            pair = (pair[0], (x_r, y_r, th_r, v_r, w_r))
        self._compute(*self.plan.sample(self.sp, t_ns, pair))

    def _on_plan_wait(self) -> None:
        """lockstep: samples held for the plan go once the wait ends, not at the next sample
        (the plant sends it only once this one is answered)."""
        self._compute(*self.plan.overdue(self.sp))
        if self.plan.has_plan or self.sp[PREDICTION] == TANGENT:
            self._plan_wait.cancel()

    def _compute(self, ready, fell_back) -> None:
        if fell_back:
            self.get_logger().warn('strategy.prediction trajectory, but the /reference source '
                                   'publishes no /reference_plan (its future is unknown): predicting '
                                   'along the tangent until one comes')
        for t_ready, pair_ready in ready:  # those held first (waited in vain: tangent prediction)
            self.publish(t_ready, *pair_ready)

    def publish(self, t_ns, odom, ref) -> None:
        self.live.apply(t_ns)
        x, y, th = odom[:3]
        x_r, y_r, th_r, v_r, _ = ref
        x_e, y_e, th_e, _, *aim = tracking_error_aim(self.sp, self.plan.tp, seconds(t_ns - self.plan.epoch_ns),
                                                     x, y, th, x_r, y_r, th_r, v_r)
        self.pub.publish(cdr.pose_stamped(t_ns, self.cfg.ros.base_frame, x_e, y_e, th_e),
                         stamp_ns=t_ns)
        self.markers.publish(t_ns, (x, y, th), aim)  # at most ros.viz_rate a second


def main(argv=None):
    raise SystemExit(run_node(ErrorTransformNode, argv))


if __name__ == '__main__':
    main()

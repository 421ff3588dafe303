"""error_transform_node: /odom + /reference -> /tracking_error, section 3.1.

Publishes geometry_msgs/PoseStamped in ``base_link``: position (x_e, y_e), yaw theta_e
of the strategy ``strategy.name``.  lockstep: pairs /odom and /reference of the same
stamp.  realtime: on each /odom, the latest fresh /reference advanced to the odom
stamp along its own twist (the exact arc of eq. 1).
"""
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry

from ..core.trajectories import pack_trajectory, unicycle_arc
from ..core.transform import pack_strategy, tracking_error
from ..core.timebase import seconds
from .. import cdr
from ..messages import pose_twist, stamp_ns
from ._common import DATA_QOS, ConfiguredNode, WARN_PERIOD, StampPairs, all_finite, run_node

class ErrorTransformNode(ConfiguredNode):
    SECTIONS = ('scenario', 'strategy')

    def __init__(self, node_name: str = 'error_transform', **kwargs):
        super().__init__(node_name, **kwargs)
        self.sp, self.tp = pack_strategy(self.cfg.strategy), pack_trajectory(self.cfg.scenario)
        self.pub = self.publisher(PoseStamped, 'tracking_error', DATA_QOS)
        self.subscription(Odometry, 'odom', self._on_odom, DATA_QOS)
        self.subscription(Odometry, 'reference', self._on_reference, DATA_QOS)
        self.pairs = StampPairs()  # lockstep: (odom, reference) of one stamp
        self.latest_ref = None  # (stamp_ns, receive_ns, pose_twist)
        self.lockstep = self.cfg.ros.mode == 'lockstep'
        tracking_error(self.sp, self.tp, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0)  # load kernels now
        unicycle_arc(0.0, 0.0, 0.0, 1.0, 1.0, 0.01)

    def _on_reference(self, msg: Odometry) -> None:
        t_ns, ref = stamp_ns(msg.header.stamp), pose_twist(msg)
        if not all_finite(*ref):
            self.get_logger().warn('non-finite /reference dropped',
                                   throttle_duration_sec=WARN_PERIOD)
            return
        if self.lockstep:
            self._paired(t_ns, self.pairs.offer(1, t_ns, ref))
        elif self.latest_ref is None or t_ns > self.latest_ref[0]:
            self.latest_ref = (t_ns, self.get_clock().now().nanoseconds, ref)

    def _on_odom(self, msg: Odometry) -> None:
        t_ns, odom = stamp_ns(msg.header.stamp), pose_twist(msg)
        if not all_finite(*odom[:3]):
            self.get_logger().warn('non-finite /odom dropped', throttle_duration_sec=WARN_PERIOD)
            return
        if self.lockstep:
            self._paired(t_ns, self.pairs.offer(0, t_ns, odom))
            return
        if self.latest_ref is None:
            return
        r_ns, recv_ns, (x_r, y_r, th_r, v_r, w_r) = self.latest_ref
        if seconds(self.get_clock().now().nanoseconds - recv_ns) > self.cfg.ros.input_timeout:
            self.get_logger().warn('/reference is stale: no tracking error published',
                                   throttle_duration_sec=WARN_PERIOD)
            return
        x_r, y_r, th_r = unicycle_arc(x_r, y_r, th_r, v_r, w_r, seconds(t_ns - r_ns))
        self.publish(t_ns, odom, (x_r, y_r, th_r, v_r, w_r))

    def _paired(self, t_ns, pair) -> None:
        if pair is not None:
            self.publish(t_ns, *pair)

    def publish(self, t_ns, odom, ref) -> None:
        x, y, th = odom[:3]
        x_r, y_r, th_r, v_r, _ = ref
        x_e, y_e, th_e, _ = tracking_error(self.sp, self.tp, self.scenario_time(t_ns),
                                           x, y, th, x_r, y_r, th_r, v_r)
        self.pub.publish(cdr.pose_stamped(t_ns, self.cfg.ros.base_frame, x_e, y_e, th_e))


def main(argv=None):
    raise SystemExit(run_node(ErrorTransformNode, argv))


if __name__ == '__main__':
    main()

"""controller_node: /tracking_error + /reference (feed-forward) -> /cmd_vel.

Control law ``controller.name``: fosmc (21)-(24), hptc (25)-(26) or kanayama.
``cmd_vel`` is geometry_msgs/TwistStamped (ros2_control diff_drive_controller, Jazzy)
or Twist (``ros.cmd_vel_stamped: false``).  Inputs older than ``ros.input_timeout``,
out of order or not finite give a zero command and a throttled warning; every command
passes the core's safe-command limits; SIGINT/SIGTERM publish a final zero.
realtime: a command is computed as each fresh tracking error arrives (the least
latency), and a watchdog timer at the control period publishes zero while the
inputs are stale or missing.
"""
import time

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry

from ..core.controllers import control, limit_command, pack_controller, pack_limits
from ..core.timebase import seconds
from .. import cdr
from ..messages import posture, stamp_ns, twist_of
from ._common import DATA_QOS, ConfiguredNode, WARN_PERIOD, StampPairs, all_finite, run_node

class ControllerNode(ConfiguredNode):
    SECTIONS = ('scenario', 'strategy', 'controller', 'fosmc', 'hptc', 'kanayama', 'limits')

    def __init__(self, node_name: str = 'controller', **kwargs):
        super().__init__(node_name, **kwargs)
        self.cp, self.lp = pack_controller(self.cfg), pack_limits(self.cfg.limits)
        self.stamped = self.cfg.ros.cmd_vel_stamped
        self.pub = self.publisher(TwistStamped if self.stamped else Twist, 'cmd_vel', DATA_QOS)
        self.subscription(PoseStamped, 'tracking_error', self._on_error, DATA_QOS)
        self.subscription(Odometry, 'reference', self._on_reference, DATA_QOS)
        self.lockstep = self.cfg.ros.mode == 'lockstep'
        self.pairs = StampPairs()  # lockstep: (tracking error, reference) of one stamp
        self.last = {'error': None, 'reference': None}  # (stamp_ns, receive_ns, values)
        self.kind_log = {k: self.get_logger().get_child(k) for k in self.last}  # own budgets
        self.prev = (0.0, 0.0)
        self.last_cmd = (None, 0.0, 0.0)  # lockstep: a re-sent step gets the same command
        self.guard_activations = self.rejected = 0
        self.dt = self.cfg.scenario.dt_control
        control(0.0, 0.1, 0.1, 0.1, 1.0, 0.0, self.cp)  # load the compiled kernels now, not
        limit_command(0.0, 0.0, 0.0, 0.0, self.dt, self.lp)  # on the first real sample
        if not self.lockstep:
            self.create_timer(self.dt, self._on_timer)

    def _accept(self, kind, t_ns, values) -> bool:
        """Keep a finite, in-order input as the latest of its kind."""
        last = self.last[kind]
        if not all_finite(*values):
            self.rejected += 1
            self.kind_log[kind].warn(f'non-finite /{kind} ignored',
                                     throttle_duration_sec=WARN_PERIOD)
            return False
        if last is not None and t_ns < last[0]:
            self.rejected += 1
            self.kind_log[kind].warn(f'out-of-order /{kind} ignored (stamp went back)',
                                     throttle_duration_sec=WARN_PERIOD)
            return False
        self.last[kind] = (t_ns, self.get_clock().now().nanoseconds, values)
        return True

    def _on_error(self, msg: PoseStamped) -> None:
        values = posture(msg)
        t_ns = stamp_ns(msg.header.stamp)
        if self.lockstep:
            self._paired(t_ns, self.pairs.offer(0, t_ns, values))
        elif self._accept('error', t_ns, values) and self._fresh():
            self.command(self.get_clock().now().nanoseconds, values, self.last['reference'][2], t_ns)

    def _on_reference(self, msg: Odometry) -> None:
        values = twist_of(msg.twist.twist)
        t_ns = stamp_ns(msg.header.stamp)
        if self.lockstep:
            self._paired(t_ns, self.pairs.offer(1, t_ns, values))
        else:
            self._accept('reference', t_ns, values)

    def _paired(self, t_ns, pair) -> None:
        if pair is None:
            return
        err, ref = pair
        if all_finite(*err, *ref):
            self.command(t_ns, err, ref)
        else:
            self.get_logger().warn('non-finite input: zero command',
                                   throttle_duration_sec=WARN_PERIOD)
            self.publish(t_ns, 0.0, 0.0)

    def _fresh(self) -> bool:
        """Both inputs present and younger than ros.input_timeout (receive time)."""
        now = self.get_clock().now().nanoseconds
        if self.last['error'] is None or self.last['reference'] is None:
            return False
        age = max(seconds(now - self.last['error'][1]), seconds(now - self.last['reference'][1]))
        return age <= self.cfg.ros.input_timeout

    def _on_timer(self) -> None:
        """Watchdog: zero while the inputs are stale or missing."""
        if self._fresh():
            return
        if self.last['error'] is not None:
            self.get_logger().warn(f'inputs older than {self.cfg.ros.input_timeout} s: zero command',
                                   throttle_duration_sec=WARN_PERIOD)
        self.prev = (0.0, 0.0)
        self.publish(self.get_clock().now().nanoseconds, 0.0, 0.0)

    def command(self, stamp, err, ref, t_ns=None) -> None:
        if self.lockstep and stamp == self.last_cmd[0]:
            return self.publish(*self.last_cmd)
        t = self.scenario_time(stamp if t_ns is None else t_ns)
        v, w, guarded = control(t, err[0], err[1], err[2], ref[0], ref[1], self.cp)
        v, w, nonfinite = limit_command(v, w, self.prev[0], self.prev[1], self.dt, self.lp)
        self.guard_activations += guarded
        if nonfinite:
            self.get_logger().warn('control law gave a non-finite command: zero sent',
                                   throttle_duration_sec=WARN_PERIOD)
        self.prev = (v, w)
        self.last_cmd = (stamp, v, w)
        self.publish(stamp, v, w)

    def publish(self, t_ns: int, v: float, w: float) -> None:
        if self.stamped:
            self.pub.publish(cdr.twist(v, w, t_ns, self.cfg.ros.base_frame))
        else:
            self.pub.publish(cdr.twist(v, w))

    def on_shutdown(self) -> None:
        """Final zero command so a real robot stops now, not after its driver's timeout."""
        self.publish(self.get_clock().now().nanoseconds, 0.0, 0.0)
        time.sleep(0.1)  # let the reliable writer deliver it before the node goes
        self.get_logger().info(f'final zero command sent; guard activations '
                               f'{self.guard_activations}, rejected inputs {self.rejected}')


def main(argv=None):
    raise SystemExit(run_node(ControllerNode, argv))


if __name__ == '__main__':
    main()

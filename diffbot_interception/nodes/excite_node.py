"""excite_node: drive a robot through the identification excitation on /cmd_vel, in real time.

Publishes :func:`~diffbot_interception.identification.excitation.excitation_profile` (steps and
chirps in v and omega, never both at once, within ``--v-max`` and ``--w-max``, ending
where it started) at ``--rate`` on ``cmd_vel`` (TwistStamped, or Twist with
``ros.cmd_vel_stamped: false``), each sample at its time on the steady clock.  It starts
once ``--wait-subscribers`` subscriptions (the driver; plus a recorder) have matched and,
with ``--wait-odom N``, once the driver's ``odom`` reaches this node and N other readers
(bringup's recorder) subscribe to it (:mod:`.odom_wait`: the bag then holds odometry
from before the first step on); it fails (exit 1) if they have not within
``--wait-timeout``.  Zero at the end of the profile
(then exit 0) and on SIGINT/SIGTERM.  ``bringup --no-plant --excite`` runs it with a
recorder; ``diffbot identify`` fits the bag.
"""
from __future__ import annotations

import argparse
import sys
import time

from geometry_msgs.msg import Twist, TwistStamped

from diffbot_interception.identification.excitation import recorded_profile
from diffbot_interception.nodes.base import ConfiguredNode
from diffbot_interception.nodes.odom_wait import OdomWait
from diffbot_interception.nodes.process import run_node
from diffbot_interception.nodes.topics import DATA_QOS
from diffbot_interception.wire.messages import set_stamp

PROGRESS_PERIOD = 2.0  # [s] between 'progress:' log lines (bringup prints one per 3 s)
RATE_RANGE = (10.0, 1000.0)  # [Hz] command rates offered (the profile's dt is <= 0.1 s)


class ExciteNode(ConfiguredNode):
    """Publish a command profile on cmd_vel in real time, then finish.

    Parameters
    ----------
    profile : (t, v, w), each ndarray of shape (n,)
        Sample times [s] (uniform, from 0), v [m/s] and omega [rad/s]; the last sample
        should be zero (:func:`~diffbot_interception.identification.excitation.excitation_profile`'s is).
    wait_subscribers : int
        Matched cmd_vel subscriptions needed before sample 0 is sent.
    wait_timeout : float
        [s] to wait for them; then the node finishes with ``exit_code`` 1.
    wait_odom : int or None
        None: do not wait for odometry; N: wait until ``odom`` has reached this node and
        N further subscriptions (recorders) are on it (:class:`.odom_wait.OdomWait`).
    node_name, **kwargs
        As rclpy.node.Node (``namespace``, ``context``, ``parameter_overrides``...).
    """

    SECTIONS = ()

    def __init__(self, profile, wait_subscribers: int = 1, wait_timeout: float = 30.0,
                 wait_odom: int | None = None, node_name: str = 'excite', **kwargs):
        super().__init__(node_name, **kwargs)
        self.t, self.v, self.w = profile
        self.dt = float(self.t[1] - self.t[0])
        self.wait_subscribers, self.wait_timeout = int(wait_subscribers), float(wait_timeout)
        self.stamped = self.cfg.ros.cmd_vel_stamped
        self.pub = self.publisher(TwistStamped if self.stamped else Twist, 'cmd_vel', DATA_QOS)
        self.odom = None if wait_odom is None else OdomWait(self, wait_odom)
        self.created = time.monotonic()
        self.start = None  # steady time [s] of sample 0
        self.sent = -1  # last sample index published
        self.finished, self.exit_code = False, 0
        self.next_progress = PROGRESS_PERIOD
        self.create_timer(self.dt, self._on_timer)
        self.get_logger().info(f'waiting for {self.wait_subscribers} subscriber(s) on '
                               f'{self.pub.pub.topic_name} (the driver, and a recorder)')

    def _ready(self) -> bool:
        """Whether the subscribers (and odometry) are there; fail after wait_timeout."""
        count = self.pub.get_subscription_count()
        if count >= self.wait_subscribers and (self.odom is None or self.odom.ready()):
            return True
        if time.monotonic() - self.created > self.wait_timeout:
            if count < self.wait_subscribers:
                why = (f'only {count} of {self.wait_subscribers} subscriber(s) on '
                       f'{self.pub.pub.topic_name}')
            else:
                why = self.odom.why_not()
            self.get_logger().error(f'{why} after {self.wait_timeout:g} s: is the driver '
                                    'running in this ROS domain, on these topics?')
            self.finished, self.exit_code = True, 1
        return False

    def _on_timer(self) -> None:
        if self.finished:
            return
        if self.start is None:
            if not self._ready():
                return
            self.start = time.monotonic()
            self.get_logger().info(f'excitation started: {self.t[-1]:g} s at '
                                   f'{1.0 / self.dt:g} Hz')
        elapsed = time.monotonic() - self.start
        k = min(int(round(elapsed / self.dt)), self.t.size - 1)
        if k > self.sent:
            self.sent = k
            self.publish(self.v[k], self.w[k])
        if elapsed >= self.next_progress:
            self.next_progress += PROGRESS_PERIOD
            self.get_logger().info(f'progress: excitation {elapsed:.0f} of {self.t[-1]:g} s')
        if k == self.t.size - 1:  # the profile's last sample is zero
            self.get_logger().info(f'excitation done: {k + 1} commands sent')
            self.finished = True

    def publish(self, v: float, w: float) -> None:
        if self.stamped:
            msg = TwistStamped()
            set_stamp(msg.header, self.get_clock().now().nanoseconds, self.cfg.ros.base_frame)
            twist = msg.twist
        else:
            msg = twist = Twist()
        twist.linear.x, twist.angular.z = float(v), float(w)
        self.pub.publish(msg)

    def before_stop(self) -> None:
        """A final zero, whatever stopped the node."""
        self.publish(0.0, 0.0)
        time.sleep(0.1)  # let the reliable writer deliver it before the node goes
        self.get_logger().info('final zero command sent')


def build_parser() -> argparse.ArgumentParser:
    """The node's own flags (ROS arguments are removed before parsing)."""
    p = argparse.ArgumentParser(
        prog='excite_node', description=__doc__.split('\n\n')[0],
        epilog='ROS arguments follow --ros-args (e.g. -p ros.cmd_vel_stamped:=false, '
               '-r cmd_vel:=/robot/cmd_vel).')
    p.add_argument('--duration', type=float, default=60.0, help='length [s], >= 12 '
                   '(default: %(default)s)')
    p.add_argument('--v-max', type=float, default=0.3,
                   help='largest |v| commanded [m/s] (default: %(default)s)')
    p.add_argument('--w-max', type=float, default=1.0,
                   help='largest |omega| commanded [rad/s] (default: %(default)s)')
    p.add_argument('--rate', type=float, default=50.0,
                   help='command rate [Hz], in [10, 1000] (default: %(default)s)')
    p.add_argument('--wait-subscribers', type=int, default=1, metavar='N',
                   help='start once N subscriptions match on cmd_vel (default: %(default)s)')
    p.add_argument('--wait-odom', type=int, default=None, metavar='N',
                   help='also wait for odometry on odom and N recorders subscribed to it '
                        '(default: do not wait for odometry)')
    p.add_argument('--wait-timeout', type=float, default=30.0, metavar='S',
                   help='fail if they have not within S seconds (default: %(default)s)')
    return p


def profile_of(args):
    """The excitation profile of parsed arguments; ValueError names the bad one."""
    if not RATE_RANGE[0] <= args.rate <= RATE_RANGE[1]:  # False for NaN too
        raise ValueError(f'rate = {args.rate!r} is out of range; allowed '
                         f'[{RATE_RANGE[0]:g}, {RATE_RANGE[1]:g}] Hz')
    try:
        return recorded_profile(args.duration, args.v_max, args.w_max, 1.0 / args.rate)
    except ValueError as exc:
        raise ValueError(str(exc).replace('excitation_profile: ', '')) from None


def main(argv=None):
    """Entry of ``excite_node``: exit 0 done or stopped, 1 no driver, 2 bad flags."""
    from rclpy.utilities import remove_ros_args
    argv = sys.argv if argv is None else argv
    args = build_parser().parse_args(remove_ros_args(argv)[1:])
    try:
        profile = profile_of(args)
    except ValueError as exc:
        print(f'excite_node: error: {exc}', file=sys.stderr)
        raise SystemExit(2) from None
    raise SystemExit(run_node(lambda: ExciteNode(profile, args.wait_subscribers,
                                                 args.wait_timeout, args.wait_odom), argv))


if __name__ == '__main__':
    main()

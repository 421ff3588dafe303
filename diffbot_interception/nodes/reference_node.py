"""reference_node: the reference robot, eq. (29) and the other trajectories.

Publishes ``/reference`` (nav_msgs/Odometry: pose and twist of the reference robot in
``odom``) and a latched ``/reference_path`` (nav_msgs/Path) for visualisers.
lockstep: on each /clock tick t_k the reference of t_k and, ahead of need, of t_k+1
(the reference does not depend on the robot, so the plant's next step never waits for
it); realtime: a wall timer at ``ros.odom_rate`` (default: the control rate).
"""
from nav_msgs.msg import Odometry, Path
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock

from ..core.timebase import ns
from ..core.trajectories import pack_trajectory, reference_state
from .. import cdr
from ..messages import quaternion_from_yaw, set_stamp, stamp_ns
from ._common import DATA_QOS, LATCHED_QOS, ConfiguredNode, run_node

PATH_POINTS = 400


class ReferenceNode(ConfiguredNode):
    SECTIONS = ('scenario',)

    def __init__(self, node_name: str = 'reference', **kwargs):
        super().__init__(node_name, **kwargs)
        self.tp = pack_trajectory(self.cfg.scenario)
        self.pub = self.publisher(Odometry, 'reference', DATA_QOS)
        self.path_pub = self.publisher(Path, 'reference_path', LATCHED_QOS)
        self.path_pub.publish(self._path())
        self.dtc_ns, self.sent_ns = ns(self.cfg.scenario.dt_control), -1
        if self.cfg.ros.mode == 'lockstep':
            self.subscription(Clock, 'clock', self._on_clock, DATA_QOS)
        else:
            self.create_timer(self.publish_period(), self._on_timer)

    def _path(self) -> Path:
        path = Path()
        set_stamp(path.header, 0, self.cfg.ros.odom_frame)
        duration = self.cfg.scenario.duration
        for i in range(PATH_POINTS + 1):
            t = duration * i / PATH_POINTS
            x, y, th = reference_state(self.tp, t)[:3]
            pose = PoseStamped()
            set_stamp(pose.header, ns(t), self.cfg.ros.odom_frame)
            pose.pose.position.x, pose.pose.position.y = x, y
            quaternion_from_yaw(th, pose.pose.orientation)
            path.poses.append(pose)
        return path

    def _on_clock(self, msg: Clock) -> None:
        t_ns = stamp_ns(msg.clock)
        if t_ns == self.sent_ns:  # the step published ahead: now publish the next one
            self.publish(t_ns + self.dtc_ns)
            self.sent_ns += self.dtc_ns
        elif t_ns > self.sent_ns:  # the first tick (or a jump ahead)
            self.publish(t_ns)
            self.publish(t_ns + self.dtc_ns)
            self.sent_ns = t_ns + self.dtc_ns
        else:  # a re-sent step or a clock that went back: answer it as it is
            self.publish(t_ns)

    def _on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds
        if self.scenario_time(now) >= 0.0:
            self.publish(now)

    def publish(self, t_ns: int) -> None:
        t = self.scenario_time(t_ns)
        x, y, th, v, w, _, _ = reference_state(self.tp, t)
        self.pub.publish(cdr.odometry(t_ns, self.cfg.ros.odom_frame, 'reference', x, y, th, v, w))


def main(argv=None):
    raise SystemExit(run_node(ReferenceNode, argv))


if __name__ == '__main__':
    main()

"""reference_node: the reference the robot follows (a built-in curve or a path), on /reference.

Publishes ``/reference`` (nav_msgs/Odometry: pose and twist of the reference in ``odom``), a
latched ``/reference_path`` (nav_msgs/Path: the reference's path, each pose stamped with when
the reference passes it) and a latched ``/reference_plan`` (std_msgs/Float64MultiArray: the
packed trajectory it follows and the stamp of its t = 0, see messages.fill_plan), which the
error transform (``strategy.prediction: trajectory``), the controller (HPTC's time) and the
plant (the goal check) evaluate with the same core function.
Sources (core.reference): eq. (29) and the other curves; ``scenario.trajectory: path`` from
``path.file`` or a nav_msgs/Path on ``path.topic`` (latched or not; frame_id must be
``ros.odom_frame``; a new one replans from the point nearest the robot's /odom without a jump
in speed; a bad one is refused with a warning and the current reference goes on).
``scenario.anchor: robot``: the scenario's initial pose in lockstep, the /odom pose at t = 0
in realtime (the reference starts then).  realtime, a path: once it holds its end and /odom is
within ``path.goal_tolerance`` of it the node exits 0, which ends bringup's run (lockstep: the
plant ends it, at a step the simulator agrees on).  lockstep: on each /clock tick t_k the reference of
t_k and, ahead of need, of t_k+1; until there is a reference (a path to wait for) the tick is
kept and answered once it comes.  realtime: a wall timer at ``ros.odom_rate``.
"""
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64MultiArray, String

from diffbot_interception.core.params import ConfigError
from diffbot_interception.core.paths.timed import PathError
from diffbot_interception.core.reference import build_reference, offline_anchor, path_samples, replan_reference
from diffbot_interception.core.timebase import ns, seconds
from diffbot_interception.core.trajectories import goal_reached, reference_end, reference_state
from diffbot_interception.nodes.base import ConfiguredNode
from diffbot_interception.nodes.inputs import all_finite
from diffbot_interception.nodes.navigations import NavigationLog
from diffbot_interception.nodes.process import run_node
from diffbot_interception.nodes.topics import DATA_QOS, LATCHED_QOS
from diffbot_interception.wire import cdr
from diffbot_interception.wire.messages import fill_path, fill_plan, path_points, pose_twist, stamp_ns

DISCOVERY_PERIOD = 0.5  #: [s] (steady clock) how often path.topic's publishers are looked at
WARM_UP = ((0.0, 0.0), (0.5, 0.0), (1.0, 0.2))  #: [m] a path timed once at start, standing
PATH_DURABILITY = (DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE)


class ReferenceNode(ConfiguredNode):
    SECTIONS = ('scenario', 'path', 'navigation')

    def __init__(self, node_name: str = 'reference', **kwargs):
        super().__init__(node_name, **kwargs)
        cfg, sc = self.cfg, self.cfg.scenario
        self.lockstep = cfg.ros.mode == 'lockstep'
        self.ref, self.epoch_ns, self.odom, self.last_path = None, self.t0_ns, None, None
        self.dtc_ns, self.sent_ns, self.pending_ns = ns(sc.dt_control), -1, None
        self.pub = self.publisher(Odometry, 'reference', DATA_QOS)
        self.path_pub = self.publisher(Path, 'reference_path', LATCHED_QOS)
        self.plan_pub = self.publisher(Float64MultiArray, 'reference_plan', LATCHED_QOS)
        self.from_topic = sc.trajectory == 'path' and not cfg.path.file
        self.path_subs = {}  # durability: subscription, as the planner's publishers offer
        if self.from_topic:
            self._match_planners()
            self.create_timer(DISCOVERY_PERIOD, self._match_planners,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
            if sc.anchor == 'robot':
                self.get_logger().warn(f'scenario.anchor robot: a path on {cfg.path.topic} is in '
                                       f'{cfg.ros.odom_frame} already and is followed as it is')
        self.finished = False  # realtime: a path's goal reached (run_node then exits 0)
        # standing (docs/standing.md): a goal reached or ended idles until the next plan
        self.standing = cfg.navigation.standing and self.from_topic and not self.lockstep
        if self.standing:
            self.navigations = NavigationLog(self.get_logger(), cfg.navigation.log_file)
            self.create_subscription(String, 'navigation_end', self._on_navigation_end, DATA_QOS)
            # compile (or load) the path kernels now, not when the first plan comes
            reference_state(replan_reference(cfg, None, WARM_UP, 0.0).tp, 0.5)
        if self.from_topic or (not self.lockstep and (sc.anchor == 'robot' or sc.trajectory == 'path')):
            self.subscription(Odometry, 'odom', self._on_odom, DATA_QOS)
        if not self.from_topic:  # realtime anchored at the robot: built once /odom is in
            try:
                ref = build_reference(cfg, anchor_pose=offline_anchor(cfg) if self.lockstep else None)
            except PathError as exc:
                raise ConfigError(f'path.file: {exc}') from None
            if self.lockstep or sc.anchor == 'world':
                self._follow(ref)
            else:  # anchored at t = 0: load its kernels now (0.2-0.3 s), not after t = 0
                build_reference(cfg, anchor_pose=(0.0, 0.0, 0.0))
        if self.lockstep:
            self.subscription(ClockMsg, 'clock', self._on_clock, DATA_QOS)
        else:
            self.create_timer(self.publish_period(), self._on_timer)

    def _follow(self, ref) -> None:
        """Follow ``ref`` from now on: latch its plan and path, log what was done to it."""
        self.ref = ref
        msg = Float64MultiArray()
        fill_plan(msg, ref.tp, self.epoch_ns)
        self.plan_pub.publish(msg)
        self.path_pub.publish(self._path())
        for warning in ref.warnings:
            self.get_logger().warn(f'path: {warning}')
        if ref.timed is not None:
            t = ref.timed
            self.get_logger().info(f'following a path of {t.length:.3g} m from t = {t.t0:.3f} s, '
                                   f'its end held from t = {t.t_end:.3f} s')

    def _path(self) -> Path:
        t, xy, theta = path_samples(self.ref, self.cfg.scenario.duration)
        msg = Path()
        fill_path(msg, [self.epoch_ns + ns(tk) for tk in t], xy, theta, self.cfg.ros.odom_frame,
                  self.epoch_ns)
        return msg

    def _match_planners(self) -> None:
        """Subscribe to path.topic with the durability each publisher offers: a latched path
        (transient local, as a late joiner needs) and a volatile one (Nav2's planner) are both
        heard, and no publisher sees a request it cannot serve."""
        for info in self.get_publishers_info_by_topic(self.cfg.path.topic):
            durability = info.qos_profile.durability
            if durability in self.path_subs or durability not in PATH_DURABILITY:
                continue
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=durability)
            self.path_subs[durability] = self.create_subscription(
                Path, self.cfg.path.topic, self._on_path, qos)

    def _on_odom(self, msg: Odometry) -> None:
        pose = pose_twist(msg)[:3]
        if all_finite(*pose):
            self.odom = (stamp_ns(msg.header.stamp), pose)

    def _on_path(self, msg: Path) -> None:
        frame, odom_frame = msg.header.frame_id, self.cfg.ros.odom_frame
        points = path_points(msg)
        key = (stamp_ns(msg.header.stamp), frame, hash(points.tobytes()))
        if key == self.last_path:
            return  # the same message on the other subscription
        self.last_path = key
        if frame != odom_frame:
            self.get_logger().warn(f'path refused: its frame_id {frame!r} is not ros.odom_frame '
                                   f'{odom_frame!r} (no tf2 here: publish it in {odom_frame!r})')
            return
        if self.lockstep:
            t_now = seconds(max(self.sent_ns, self.pending_ns or 0))
        else:
            t_now = max(0.0, seconds(self.get_clock().now().nanoseconds - self.epoch_ns))
        robot_xy = None if self.odom is None else self.odom[1][:2]
        try:
            ref = replan_reference(self.cfg, self.ref, points, t_now, robot_xy)
        except PathError as exc:
            self.get_logger().warn(f'path of {len(msg.poses)} poses refused: {exc}')
            return
        self._follow(ref)
        if self.standing:
            self.navigations.plan(t_now, len(msg.poses))
        if self.pending_ns is not None:  # lockstep: the tick that waited for a reference
            self._on_clock_ns(self.pending_ns)

    def _on_clock(self, msg: ClockMsg) -> None:
        self._on_clock_ns(stamp_ns(msg.clock))

    def _on_clock_ns(self, t_ns: int) -> None:
        if self.ref is None:
            self.pending_ns = t_ns
            return
        self.pending_ns = None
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
        if now < self.t0_ns:
            return
        if self.ref is None and self.odom is not None and not self.from_topic:
            self.epoch_ns = max(self.t0_ns, self.odom[0])  # anchor: the reference starts now
            self.get_logger().info('anchored at the robot: (%.3f, %.3f, %.3f)' % self.odom[1])
            self._follow(build_reference(self.cfg, anchor_pose=self.odom[1]))
        if self.ref is not None:
            self.publish(now)
            if not self.standing:
                self.finished = self._at_goal(now)
            elif self._at_goal(now):
                self._idle('reached')

    def _at_goal(self, now: int) -> bool:
        """realtime: the reference holds a path's end and the last /odom is within
        path.goal_tolerance of it: the run is over (with a real robot nobody else ends it)."""
        end = reference_end(self.ref.tp)
        if self.odom is None or not goal_reached(end, seconds(now - self.epoch_ns), *self.odom[1][:2],
                                                  self.cfg.path.goal_tolerance):
            return False
        self.get_logger().info('goal reached: robot within path.goal_tolerance of the end')
        return True

    def _on_navigation_end(self, msg) -> None:
        """standing: follow_path_node ended the goal (its result's name): idle."""
        if self.ref is not None:
            self._idle(msg.data)

    def _idle(self, result: str) -> None:
        """standing: no reference until the next plan (the controller sends its zero)."""
        self.ref = None
        self.navigations.end(seconds(self.get_clock().now().nanoseconds - self.epoch_ns), result)

    def publish(self, t_ns: int) -> None:
        x, y, th, v, w, _, _ = reference_state(self.ref.tp, seconds(t_ns - self.epoch_ns))
        if not all_finite(x, y, th, v, w):
            self.get_logger().error('non-finite reference not published', throttle_duration_sec=2.0)
            return
        self.pub.publish(cdr.odometry(t_ns, self.cfg.ros.odom_frame, 'reference', x, y, th, v, w),
                         stamp_ns=t_ns)
        if self.standing and self.odom is not None:
            self.navigations.sample(self.odom[1][:2], (x, y))


def main(argv=None):
    raise SystemExit(run_node(ReferenceNode, argv))


if __name__ == '__main__':
    main()

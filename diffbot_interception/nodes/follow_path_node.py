"""follow_path_node: Nav2's ``follow_path`` action (nav2_msgs/action/FollowPath) for our follower.

The node a navigator (bt_navigator, nav2_simple_commander) calls as it calls Nav2's
controller server.  It is a process of its own (bringup --standing starts it): rclpy turns
a goal into Python objects on this node's executor (100,000 poses take seconds), which
cannot delay a command here.  A path in ``navigation.global_frame`` (map) is moved into
odom first (:mod:`.map_frame`: tf2, else a localization pose, else INVALID_PATH).  An
accepted goal's path is checked (core.navigation:
INVALID_PATH; INVALID_CONTROLLER for a controller_id not ours), then forwarded to the
reference node on ``plan`` (nav_msgs/Path, latched); at ``navigation.feedback_rate`` the goal
is judged from ``odom`` and ``reference`` (goal checker: NONE; progress checker:
FAILED_TO_MAKE_PROGRESS; tracking error: NO_VALID_CONTROL) and feedback (distance_to_goal,
speed) is sent.  An ending goal (success, failure, cancel) is announced on
``navigation_end`` (std_msgs/String, the result's name): the reference node idles, the
controller sends its zero, and the result goes out once that zero is seen on ``cmd_vel``
(at most STOP_WAIT later).  A new goal preempts the active one as Nav2's controller server
does: the old one is aborted (error_code NONE, "preempted"), the robot goes on along the
new path without stopping.  A driver restart (odometry silent beyond
``navigation.odom_timeout``, or jumping beyond ``navigation.odom_jump``: core.odom_watch)
aborts the active goal with TF_ERROR.  Without nav2_msgs the node logs one line and idles.
"""
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.task import Future
from std_msgs.msg import String

from diffbot_interception.core.navigation import CONTROLLER_IDS, GoalJudge, check_path
from diffbot_interception.core.odom_watch import OdomWatch
from diffbot_interception.nav2_interfaces import follow_path, off_line
from diffbot_interception.nodes.inputs import InputClock
from diffbot_interception.nodes.managed import ManagedNode
from diffbot_interception.nodes.map_frame import MapFrame, plan_bytes
from diffbot_interception.nodes.process import run_node
from diffbot_interception.nodes.topics import DATA_QOS, LATCHED_QOS
from diffbot_interception.wire.messages import pose_twist, twist_of, yaw_from_quaternion

STOP_WAIT = 1.5  #: [s] longest wait for the controller's zero before a goal's result
RESULT_NAMES = {'NONE': 'succeeded', 'FAILED_TO_MAKE_PROGRESS': 'failed_to_make_progress',
                'NO_VALID_CONTROL': 'no_valid_control', 'CANCELED': 'canceled',
                'TF_ERROR': 'odometry_lost'}


def goal_points(path):
    """(x, y, yaw) of each pose, and the frames (header's first) of a nav_msgs/Path."""
    points = [(p.pose.position.x, p.pose.position.y, yaw_from_quaternion(p.pose.orientation))
              for p in path.poses]
    return points, [path.header.frame_id, *{p.header.frame_id for p in path.poses}]


class FollowPathNode(ManagedNode):  # realtime: a lifecycle node (README "With Nav2")
    SECTIONS = ('navigation',)
    EXECUTOR = SingleThreadedExecutor   # the goals' coroutines are tasks of this executor

    def __init__(self, node_name: str = 'follow_path', **kwargs):
        super().__init__(node_name, **kwargs)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.pose = self.speed = self.ref_xy = self.active = None
        self.zero_ns = -1   # steady time of the latest zero command seen on cmd_vel
        self.cmd_zero = False   # the latest command seen on cmd_vel is a zero
        self.ages = InputClock.of(self)   # steady, or /clock with use_sim_time
        nav = self.cfg.navigation
        self.watch = OdomWatch(nav.odom_timeout, nav.odom_jump)   # a driver restart
        self.plan_pub = self.create_publisher(Path, 'plan', LATCHED_QOS)
        self.end_pub = self.create_publisher(String, 'navigation_end', DATA_QOS)
        # inputs not counted on /diagnostics: idle between goals is this node's normal state
        self.create_subscription(Odometry, 'odom', self._on_odom, DATA_QOS)
        self.create_subscription(Odometry, 'reference', self._on_reference, DATA_QOS)
        cmd = TwistStamped if self.cfg.ros.cmd_vel_stamped else Twist
        self.create_subscription(cmd, 'cmd_vel', self._on_cmd, DATA_QOS)
        interface = follow_path()
        if not interface:
            self.get_logger().error(off_line('follow_path action', interface))
            return
        self.action = interface.cls
        self.map_frame = MapFrame(self)
        ActionServer(self, self.action, 'follow_path', execute_callback=self._execute,  # inactive: refused
                     goal_callback=lambda _g: GoalResponse.ACCEPT if self.activated else GoalResponse.REJECT,
                     cancel_callback=lambda _handle: CancelResponse.ACCEPT)
        self.create_timer(1.0 / self.cfg.navigation.feedback_rate, self._on_timer)
        self.get_logger().info('follow_path action server ready (nav2_msgs/action/FollowPath)')

    def stop_outputs(self) -> None:
        """Deactivated (:mod:`.managed`): the active goal ends (UNKNOWN), the reference idles."""
        if self.active is not None and not self.active['verdict'].done():
            self.end_pub.publish(String(data='deactivated'))
            self.active['verdict'].set_result(('UNKNOWN', 'abort', 'follow_path was deactivated'))

    def _on_odom(self, msg) -> None:
        x, y, th, v, _w = pose_twist(msg)
        self.pose, self.speed = (x, y, th), v
        self.watch.offer(self.ages.monotonic(), x, y, v)
        if self.watch.jumped:   # a reset: end the goal now, not at the next feedback tick
            self._on_timer()

    def _on_reference(self, msg) -> None:
        self.ref_xy = (msg.pose.pose.position.x, msg.pose.pose.position.y)

    def _on_cmd(self, msg) -> None:
        self.cmd_zero = twist_of(msg) == (0.0, 0.0)
        if self.cmd_zero:
            self.zero_ns = self.steady.now().nanoseconds

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    async def _execute(self, handle):
        """One goal, start to result (a coroutine: the executor runs the others meanwhile)."""
        Result, req = self.action.Result, handle.request
        points, frames = goal_points(req.path)
        if req.controller_id not in CONTROLLER_IDS:
            return self._end(handle, Result.INVALID_CONTROLLER, 'abort', (
                f'controller_id {req.controller_id!r} is not ours: use one of {list(CONTROLLER_IDS)}'))
        if self.map_frame.applies(frames):   # Nav2 plans in map: into odom, or refused
            points, why = self.map_frame.to_odom(points)
            if why:
                return self._end(handle, Result.INVALID_PATH, 'abort', why)
            frames = [self.cfg.ros.odom_frame]
        why = check_path(points, frames, self.cfg.ros.odom_frame)
        if why:
            return self._end(handle, Result.INVALID_PATH, 'abort', why)
        if self.active is not None:   # Nav2's preemption: the old goal ends, the robot goes on
            self.active['verdict'].set_result(('NONE', 'abort', 'preempted by a new goal'))
        goal = {'handle': handle, 'judge': GoalJudge(points, self._now(), self.cfg.navigation),
                'verdict': Future(), 'stop': None}
        self.active, self.ref_xy = goal, None
        self.watch.clear()   # the goal's path is in the odometry's frame of now
        self.plan_pub.publish(plan_bytes(points, self.cfg.ros.odom_frame,   # stamped now: a
                                         self.get_clock().now().nanoseconds))   # repeat is a new plan
        self.get_logger().info(f'goal accepted: {len(points)} poses, forwarded on plan')
        code, state, message = await goal['verdict']
        return self._end(handle, getattr(Result, code), state, message)

    def _end(self, handle, code: int, state: str, message: str):
        getattr(handle, state)()
        self.get_logger().info(f'goal {state}: error_code {code}: {message}')
        return self.action.Result(error_code=code, error_msg=message)

    def _on_timer(self) -> None:
        self.watch.tick(self.ages.monotonic())   # our own stall is not the driver's silence
        goal = self.active
        if goal is None:
            return
        if goal['verdict'].done():
            self.active = None if self.active is goal else self.active
            return
        if goal['stop'] is not None:
            self._stopping(goal)
        elif goal['handle'].is_cancel_requested:
            self._stop(goal, 'CANCELED', 'canceled', 'canceled by the navigator')
        elif self.watch.reason(self.ages.monotonic()):   # README: "a driver restart"
            self._stop(goal, 'TF_ERROR', 'abort', self.watch.reason(self.ages.monotonic()))
        else:
            code, message = goal['judge'].step(self._now(), self.pose, self.ref_xy)
            if code:
                self._stop(goal, code, 'succeed' if code == 'NONE' else 'abort', message)
            else:
                distance = goal['judge'].distance_to_goal(self.pose)
                goal['handle'].publish_feedback(self.action.Feedback(
                    distance_to_goal=distance, speed=float(self.speed or 0.0)))

    def _stop(self, goal, code: str, state: str, message: str) -> None:
        """The goal ends: the reference idles; the result waits for the zero command."""
        self.end_pub.publish(String(data=RESULT_NAMES[code]))
        goal['stop'] = (self.steady.now().nanoseconds, code, state, message)

    def _stopping(self, goal) -> None:
        since, code, state, message = goal['stop']
        waited = (self.steady.now().nanoseconds - since) * 1e-9
        silent = code == 'TF_ERROR' and self.cmd_zero   # no odometry: the controller's zero came
        if self.zero_ns > since or waited > STOP_WAIT or silent:
            if self.zero_ns <= since and not silent:
                message += f' (no zero command seen on cmd_vel within {STOP_WAIT:g} s)'
            code = 'NONE' if code == 'CANCELED' else code
            goal['verdict'].set_result((code, state, message))
            self.active = None


def main(argv=None):
    raise SystemExit(run_node(FollowPathNode, argv))


if __name__ == '__main__':
    main()

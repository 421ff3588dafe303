"""bringup --no-plant --standing under a stand-in navigator playing Nav2's bt_navigator.

The navigator (this test's ActionClient on ``follow_path``, nav2_msgs/action/FollowPath)
sends, watches feedback, cancels, preempts and reads the error codes; the driver is a
stand-in of this file: a unicycle whose v and omega follow the command through a first-order
lag of its own (TAU, limits, a command older than 0.5 s counts as zero), odometry at 50 Hz.
Real processes over Fast DDS, each test in a domain of its own; in conftest's SERIAL group
(the navigations are wall time).  bringup's refusals of what a standing session cannot be
(nothing timed) are in test_standing_refusals.py.
"""
import json
import math
import time

import pytest

from diffbot_interception.nav2_interfaces import follow_path
from diffbot_interception.testing.navigator import line
from diffbot_interception.testing.standing import standing_graph

FP = follow_path()
pytestmark = pytest.mark.skipif(not FP, reason=FP.reason)
class Driver:
    """The stand-in driver: cmd_vel (TwistStamped) in, odom out; ``frozen``: never moves."""

    TAU, V_MAX, W_MAX, RATE = 0.15, 0.9, 3.0, 50.0
    REORDER = 0.2  #: [s] a command may be taken this long after a result sent after it

    def __init__(self, node, frozen=False):
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Odometry
        self.Odometry, self.frozen = Odometry, frozen
        self.s = [0.0, 0.0, 0.0, 0.0, 0.0]
        self.cmd, self.cmd_at, self.commands = (0.0, 0.0), -1.0, []   # (monotonic, v, w)
        self.pub = node.create_publisher(Odometry, 'odom', 100)
        node.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd, 100)
        node.create_timer(1.0 / self.RATE, self._step)

    def _on_cmd(self, msg):
        self.cmd, self.cmd_at = (msg.twist.linear.x, msg.twist.angular.z), time.monotonic()
        self.commands.append((self.cmd_at, *self.cmd))

    def _step(self):
        dt = 1.0 / self.RATE
        v_c, w_c = self.cmd if time.monotonic() - self.cmd_at < 0.5 else (0.0, 0.0)
        x, y, th, v, w = self.s
        if not self.frozen:
            v += (max(-self.V_MAX, min(self.V_MAX, v_c)) - v) * dt / self.TAU
            w += (max(-self.W_MAX, min(self.W_MAX, w_c)) - w) * dt / self.TAU
            x, y, th = x + v * math.cos(th) * dt, y + v * math.sin(th) * dt, th + w * dt
        self.s = [x, y, th, v, w]
        msg = self.Odometry()
        self.last = (time.time_ns(), x, y, th)   # what a localization stand-in sees
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.last[0], 10**9)
        msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(th / 2), math.cos(th / 2)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, w
        self.pub.publish(msg)

    def zero_between(self, t0, t1) -> bool:
        return any(t0 <= t <= t1 and v == 0.0 and w == 0.0 for t, v, w in self.commands)

    def stopped_before(self, t_from, t_end, lis=None) -> bool:
        """The last command received by ``t_end`` + REORDER is a zero received after
        ``t_from``, and a command that moved the robot came before it (the zero stopped a
        motion).  follow_path sends the result once it has seen the zero on cmd_vel, but
        this process hears the result and cmd_vel on two DDS readers, in either order: the
        zero may be taken up to REORDER after the result (``lis``: spun that long first)."""
        if lis is not None:
            lis.spin_for(self.REORDER)
        sent = [c for c in self.commands if c[0] <= t_end + self.REORDER]
        moving = [c for c in sent if c[1] != 0.0 or c[2] != 0.0]
        return (bool(sent) and bool(moving) and sent[-1][1:] == (0.0, 0.0)
                and sent[-1][0] >= t_from and sent[-1][0] > moving[-1][0])


def test_standing_session_under_a_navigator(tmp_path):
    from action_msgs.msg import GoalStatus
    R = FP.cls.Result
    with standing_graph(tmp_path, Driver) as graph:
        lis, driver, nav, run = graph.lis, graph.stand_ins, graph.nav, graph.run
        # 1. success: feedback at >= 5 Hz, distance shrinking, NONE, the robot at the end
        first = nav.wait(nav.send(nav.goal(line(0.0, 0.0, 1.2, 0.0))))
        assert (first['status'], first['code']) == (GoalStatus.STATUS_SUCCEEDED, R.NONE), first['msg']
        fb = first['feedback']
        assert len(fb) >= 5 and fb[0][1] > fb[-1][1] + 0.5
        gaps = [b[0] - a[0] for a, b in zip(fb, fb[1:])]
        assert sorted(gaps)[len(gaps) // 2] <= 0.2, 'feedback slower than 5 Hz'
        assert max(s for _, _, s in fb) > 0.1
        assert math.hypot(driver.s[0] - 1.2, driver.s[1]) < 0.25
        assert driver.stopped_before(first['sent'], first['ended'], lis), 'no zero before the result'
        # 2. the session goes on: a second goal, back along y
        second = nav.wait(nav.send(nav.goal(line(1.2, 0.0, 1.2, 1.0))))
        assert (second['status'], second['code']) == (GoalStatus.STATUS_SUCCEEDED, R.NONE), second['msg']
        # 3. refusals: one pose, a path in map (both remedies named), a controller not ours
        one = nav.wait(nav.send(nav.goal([(2.0, 2.0)])))
        assert (one['status'], one['code']) == (GoalStatus.STATUS_ABORTED, R.INVALID_PATH)
        in_map = nav.wait(nav.send(nav.goal(line(1.2, 1.0, 2.0, 1.0), frame='map')))
        assert (in_map['status'], in_map['code']) == (GoalStatus.STATUS_ABORTED, R.INVALID_PATH)
        assert 'global_frame: odom' in in_map['msg'] and 'amcl_pose' in in_map['msg']
        other = nav.wait(nav.send(nav.goal(line(1.2, 1.0, 2.0, 1.0), controller_id='MPPI')))
        assert (other['status'], other['code']) == (GoalStatus.STATUS_ABORTED, R.INVALID_CONTROLLER)
        # 4. preemption: the old goal ends, the robot does not stop between them
        old = nav.send(nav.goal(line(1.2, 1.0, 1.2, 3.0, 41)))
        assert lis.spin_for(20.0, lambda: driver.s[3] > 0.3), 'the robot did not start'
        new = nav.send(nav.goal(line(driver.s[0], driver.s[1], 0.4, 2.4)))
        nav.wait(old)
        assert old['status'] == GoalStatus.STATUS_ABORTED and 'preempted' in old['msg']
        speeds = []   # the robot's own speed over the switch (a lone stale zero under load
        lis.spin_for(1.0, lambda: speeds.append(driver.s[3]))   # barely slows the lag)
        assert min(speeds) > 0.15, f'the robot stopped at the preemption: {min(speeds):.3f} m/s'
        nav.wait(new)
        assert (new['status'], new['code']) == (GoalStatus.STATUS_SUCCEEDED, R.NONE), new['msg']
        # 5. cancel: a zero command, then CANCELED
        far = nav.send(nav.goal(line(0.4, 2.4, 0.4, 0.0, 41)))
        assert lis.spin_for(20.0, lambda: driver.s[3] > 0.3), 'the robot did not start'
        t_cancel = time.monotonic()
        nav.cancel(far)
        nav.wait(far)
        assert far['status'] == GoalStatus.STATUS_CANCELED
        assert driver.stopped_before(t_cancel, far['ended'], lis), 'no zero command before CANCELED'
        lis.spin_for(2.0)
        assert abs(driver.s[3]) < 0.05, 'the robot still moves after the cancel'
    out, err = graph.out, graph.err
    records = [json.loads(x) for x in (run / 'navigations.jsonl').read_text().splitlines()]
    # a goal reached: the reference node (path.goal_tolerance, 50 Hz) waits 0.3 s for follow_path's
    # verdict (10 Hz goal checker: 'succeeded') before it ends the navigation 'reached' itself;
    # a loaded machine may still let it end first (both are documented ends of a navigation)
    ends = [r['result'] for r in records]
    assert all(e in ('succeeded', 'reached') for e in ends[:3]) and ends[3] == 'canceled', ends
    assert records[2]['plans'] == 2   # the preempted goal and its successor: one navigation
    assert all(r['tracking_error_mean_m'] is not None and r['duration_s'] > 0.5 for r in records)
    assert out.count('bringup: navigation ') == 4, out
    assert 'standing session ended: 4 navigation(s)' in out
    assert 'scenario time elapsed' not in out + err


@pytest.mark.parametrize('settings, code, says, result', [
    (('navigation.movement_time_allowance=3.0', 'navigation.max_tracking_error=50.0'),
     'FAILED_TO_MAKE_PROGRESS', 'required_movement_radius', 'failed_to_make_progress'),
    (('navigation.max_tracking_error=0.3',), 'NO_VALID_CONTROL', 'max_tracking_error',
     'no_valid_control'),
])
def test_a_robot_that_does_not_move(tmp_path, settings, code, says, result):
    """A driver that never moves: the progress checker (allowance 3 s) or, sooner, the
    tracking error (the reference leaves the robot behind) ends the goal."""
    from action_msgs.msg import GoalStatus
    with standing_graph(tmp_path, lambda node: Driver(node, frozen=True), *settings) as graph:
        driver, nav = graph.stand_ins, graph.nav
        g = nav.wait(nav.send(nav.goal(line(0.0, 0.0, 3.0, 0.0))), timeout=30.0)
        assert (g['status'], g['code']) == (GoalStatus.STATUS_ABORTED,
                                            getattr(FP.cls.Result, code)), g['msg']
        assert says in g['msg']
        if code == 'FAILED_TO_MAKE_PROGRESS':
            assert 2.5 < g['ended'] - g['sent'] < 15.0
        assert driver.stopped_before(g['sent'], g['ended'], graph.lis)
    records = [json.loads(x) for x in (graph.run / 'navigations.jsonl').read_text().splitlines()]
    assert [r['result'] for r in records] == [result]


def test_plans_on_the_topic_are_followed_one_after_another(tmp_path):
    """Without the action: a nav_msgs/Path on ``plan`` is followed to its end (result
    'reached', path.goal_tolerance), the controller's zero follows, and the next plan on the
    same topic starts the next navigation of the same session."""
    from nav_msgs.msg import Path
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    stand_ins = lambda node: (Driver(node), node.create_publisher(Path, 'plan', qos))  # noqa: E731
    log = tmp_path / 'run' / 'navigations.jsonl'
    results = lambda: log.read_text().splitlines() if log.exists() else []  # noqa: E731
    # the graph is up once follow_path is (it starts last; the navigator waits for it)
    with standing_graph(tmp_path, stand_ins, 'path.goal_tolerance=0.08',
                        node_name='stand_in_planner') as graph:
        lis, (driver, planner), nav = graph.lis, graph.stand_ins, graph.nav
        for k, points in enumerate((line(0.0, 0.0, 1.0, 0.0), line(1.0, 0.0, 1.0, 0.8))):
            planner.publish(nav.goal(points).path)
            assert lis.spin_for(40.0, lambda: len(results()) > k), f'plan {k} not ended'  # noqa: B023 (called within this iteration)
            end = points[-1]
            assert math.hypot(driver.s[0] - end[0], driver.s[1] - end[1]) < 0.1
            lis.spin_for(1.0)
            assert driver.commands[-1][1:] == (0.0, 0.0), 'no zero after the goal'
    assert [json.loads(x)['result'] for x in results()] == ['reached', 'reached']
    assert graph.out.count('bringup: navigation ') == 2, graph.out


class Localization:
    """AMCL's part: the robot's pose in ``map`` on ``amcl_pose`` (PoseWithCovarianceStamped,
    transient local, 5 Hz), stamped as the odometry it was taken from.  Its map is odom
    shifted by (DX, DY) and turned by YAW: the odometry drifted that much since the start."""

    DX, DY, YAW = 1.5, -1.0, 0.5

    def __init__(self, node, driver):
        from geometry_msgs.msg import PoseWithCovarianceStamped
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        self.Msg, self.driver = PoseWithCovarianceStamped, driver
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub = node.create_publisher(PoseWithCovarianceStamped, 'amcl_pose', qos)
        node.create_timer(0.2, self._publish)

    def in_map(self, x, y, th=0.0):
        c, s = math.cos(self.YAW), math.sin(self.YAW)
        return self.DX + c * x - s * y, self.DY + s * x + c * y, th + self.YAW

    def _publish(self):
        if getattr(self.driver, 'last', None) is None:
            return
        t_ns, x, y, th = self.driver.last
        mx, my, mth = self.in_map(x, y, th)
        msg = self.Msg()
        msg.header.frame_id = 'map'
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 10**9)
        msg.pose.pose.position.x, msg.pose.pose.position.y = mx, my
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(mth / 2), math.cos(mth / 2)
        self.pub.publish(msg)


def test_a_path_in_map_is_followed_in_odom_by_the_localization_pose(tmp_path):
    """No tf2 here: follow_path takes map -> odom from amcl_pose and the odometry at its
    stamp; the robot ends where the map goal is in odom (not at the map coordinates)."""
    from action_msgs.msg import GoalStatus
    def stand_ins(node):
        driver = Driver(node)
        return driver, Localization(node, driver)

    with standing_graph(tmp_path, stand_ins) as graph:
        lis, (driver, amcl), nav = graph.lis, graph.stand_ins, graph.nav
        lis.spin_for(2.0)   # a few localization poses, matched to the odometry
        in_odom = line(0.0, 0.0, 1.2, 0.5)   # where the robot is to go, as its odometry has it
        in_map = [amcl.in_map(x, y)[:2] for x, y in in_odom]
        g = nav.wait(nav.send(nav.goal(in_map, frame='map')))
        assert (g['status'], g['code']) == (GoalStatus.STATUS_SUCCEEDED, FP.cls.Result.NONE), g['msg']
        x, y = driver.s[:2]
        assert math.hypot(x - 1.2, y - 0.5) < 0.25, (x, y)
        assert math.hypot(x - in_map[-1][0], y - in_map[-1][1]) > 0.5   # not the map coordinates

"""Issue 11 end to end: a planner's nav_msgs/Path followed by the lockstep graph, as processes.

A stand-in planner (standin_planner.py, a process of its own) latches shapes on ``plan`` the
way Nav2's planner server does, starting at the robot's pose like a plan would; bringup runs
the paper's graph (interception + FOSMC, simulated plant) with ``scenario.trajectory=path``.
The bags are read back with mcap_ros2; distances to the shapes are measured here, to the
shapes' own dense samples, not with the package's path_error.  The rounded rectangle
latched before the graph starts (lockstep, nothing timed) is in test_graph_path_lockstep.py,
in the parallel pass; here (conftest's SERIAL) the replans, which the planner sends at
/clock times while the lockstep graph runs on, and the realtime run.
"""
import contextlib
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages

from diffbot_interception.core.params import load_config
from diffbot_interception.core.paths.timed import lemniscate
from diffbot_interception.testing import standin_planner
from diffbot_interception.testing.rosgraph import graph_env, next_domain, node_log, run_bringup

PLANNER = Path(standin_planner.__file__)
ROBOT = (6.0, 2.0, math.pi)  # config/paper_circle.yaml: scenario.x0, y0, theta0
PATH_SET = ('--set', 'scenario.trajectory=path', 'scenario.v_d=1.0', 'perturbation.enabled=false')


def at_robot(points, pose=ROBOT):
    """``points`` (n, 2) moved rigidly so that they start at the robot, along its heading."""
    p = np.asarray(points, dtype=float)
    d = p[1] - p[0]
    a = pose[2] - math.atan2(d[1], d[0])
    c, s = math.cos(a), math.sin(a)
    q = p - p[0]
    return np.column_stack((pose[0] + c * q[:, 0] - s * q[:, 1], pose[1] + s * q[:, 0] + c * q[:, 1]))


def distance_to(shape, xy):
    """Distance [m] from each row of ``xy`` to the nearest of the dense points ``shape``."""
    return np.array([np.min(np.hypot(*(shape - p).T)) for p in xy])


def read_topic(bag, topic):
    """[(stamp [s], message)] of one topic, first message of each stamp."""
    seen, out = set(), []
    for m in read_ros2_messages(str(bag / 'bag_0.mcap'), topics=[topic]):
        h = m.ros_msg.header.stamp
        t = h.sec * 10**9 + h.nanosec
        if t not in seen:
            seen.add(t)
            out.append((t * 1e-9, m.ros_msg))
    return sorted(out, key=lambda r: r[0])


def odom_of(bag):
    rows = read_topic(bag, '/odom')
    yaw = lambda q: math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))  # noqa: E731 (a local callable kept short)
    return np.array([t for t, _ in rows]), np.array([
        (m.pose.pose.position.x, m.pose.pose.position.y, yaw(m.pose.pose.orientation),
         m.twist.twist.linear.x, m.twist.twist.angular.z) for _, m in rows])


@contextlib.contextmanager
def planner(tmp, domain, entries):
    """The stand-in planner publishing ``entries`` (see standin_planner.py), killed after."""
    schedule = tmp / 'schedule.json'
    schedule.write_text(json.dumps(entries))
    with open(tmp / 'planner.log', 'w') as log:
        proc = subprocess.Popen([sys.executable, str(PLANNER), str(schedule)], env=graph_env(domain),
                                stdout=log, stderr=subprocess.STDOUT)
    try:
        yield proc
    finally:
        proc.kill()
        proc.wait(timeout=10)


LEMNISCATE = 1.0  #: half width [m]: tips of curvature 3 1/m, crawled at path.max_yaw_rate
SHIFT = np.array([0.02, -0.02])  #: the replan at 3 s: the same figure, 2.8 cm aside


@pytest.fixture(scope='module')
def replan_run(tmp_path_factory):
    """Bad paths first (all refused but one usable after cleaning), then the lemniscate with
    NaN rows and repeated points; at 3 s a replan 2.8 cm aside, at 5 s 100,000 poses."""
    tmp = tmp_path_factory.mktemp('lem')
    lem = at_robot(lemniscate(LEMNISCATE, 400))
    dirty = lem.tolist()
    dirty[50] = [None, dirty[50][1]]  # NaN rows (JSON null)
    dirty[120] = [dirty[120][0], None]
    dirty[200:200] = [dirty[200]] * 3  # repeated points
    big = at_robot(lemniscate(LEMNISCATE, 100_000)) + SHIFT
    first = {'at': None, 'wait_subscriber': True}  # in order, each heard: the start waits
    schedule = [{**first, 'frame': 'map', 'points': lem.tolist()},
                {**first, 'points': []},
                {**first, 'points': [lem[0].tolist()] * 3},
                {**first, 'points': dirty, 'latched': False},
                {'at': 3.0, 'points': (lem + SHIFT).tolist()},
                {'at': 5.0, 'points': big.tolist(), 'pause': 2.0}]
    domain = next_domain()
    with planner(tmp, domain, schedule):
        # the 100,000-pose path takes the reference node 3 s here, and over 10 s under the load
        # of a full suite: in the composed process that holds every node, so the stall watch
        # gets a longer budget than its default
        proc = run_bringup(tmp / 'run', *PATH_SET, 'ros.lockstep_stall_timeout=60', '--duration',
                           '40', domain=domain, timeout=300)
    return tmp / 'run', proc, lem


def test_bad_paths_are_refused_with_a_warning_and_never_a_bad_command(replan_run):
    out, proc, _ = replan_run
    assert proc.returncode == 0, proc.stderr + proc.stdout
    log = node_log(out, 'reference').read_text()
    for expected in ("frame_id 'map' is not ros.odom_frame 'odom'", 'empty path',
                     'one pose', 'non-finite values', 'repeated waypoints',
                     'thinned 100000 waypoints'):
        assert expected in log, expected
    assert 'Traceback' not in log
    cmds = [(m.twist.linear.x, m.twist.angular.z) for _, m in read_topic(out / 'bag', '/cmd_vel')]
    refs = [(m.pose.pose.position.x, m.twist.twist.linear.x) for _, m in
            read_topic(out / 'bag', '/reference')]
    assert cmds and np.isfinite(cmds).all() and np.isfinite(refs).all()


def test_replanning_takes_over_without_a_jump_in_speed(replan_run):
    out, proc, lem = replan_run
    assert proc.returncode == 0, proc.stderr + proc.stdout
    cfg = load_config(out / 'params.yaml')
    rows = read_topic(out / 'bag', '/reference')
    t = np.array([r[0] for r in rows])
    v = np.array([m.twist.twist.linear.x for _, m in rows])
    assert np.all(np.diff(t) > 0)
    accel = np.abs(np.diff(v)) / np.diff(t)
    assert accel.max() <= 1.01 * cfg.path.max_accel, f'speed jumps: {accel.max():.3g} m/s^2'
    assert v[(t > 2.9) & (t < 3.5)].min() > 0.1, 'the reference stopped at the replan'
    ts, odom = odom_of(out / 'bag')
    assert ts[-1] < 35.0, 'the run did not end at the goal'
    dense = at_robot(lemniscate(LEMNISCATE, 40_000))
    for lo, hi, shape in ((2.0, 3.0, dense), (3.5, 5.0, dense + SHIFT), (6.0, ts[-1], dense + SHIFT)):
        sel = (ts >= lo) & (ts <= hi)
        d = distance_to(shape, odom[sel][::10, :2])
        assert d.max() < 0.05, f'{d.max():.3f} m from the path in force in [{lo}, {hi:.1f}] s'
    assert math.hypot(*(odom[-1, :2] - (lem[-1] + SHIFT))) < 0.10


class LagDriver:
    """A stand-in robot driver in the test process: cmd_vel (TwistStamped) in, odom out at
    50 Hz; its own dynamics: a first-order lag of 0.1 s toward the command, |v| <= 1 m/s,
    |w| <= 3 rad/s, braking to zero without a command for 0.5 s (not our plant's model)."""

    TAU, V_MAX, W_MAX, RATE = 0.1, 1.0, 3.0, 50.0

    def __init__(self, listener, pose):
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Odometry
        self.lis, self.s = listener, [*pose, 0.0, 0.0]
        self.cmd, self.cmd_at, self.commands = (0.0, 0.0), -1.0, []
        self.pub = listener.node.create_publisher(Odometry, 'odom', 100)
        listener.node.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd, 100)
        listener.node.create_timer(1.0 / self.RATE, self._step)
        self.Odometry = Odometry

    def _on_cmd(self, msg):
        self.cmd, self.cmd_at = (msg.twist.linear.x, msg.twist.angular.z), time.monotonic()
        self.commands.append(self.cmd)

    def _step(self):
        dt = 1.0 / self.RATE
        v_c, w_c = self.cmd if time.monotonic() - self.cmd_at < 0.5 else (0.0, 0.0)
        x, y, th, v, w = self.s
        v += (max(-self.V_MAX, min(self.V_MAX, v_c)) - v) * dt / self.TAU
        w += (max(-self.W_MAX, min(self.W_MAX, w_c)) - w) * dt / self.TAU
        x, y, th = x + v * math.cos(th) * dt, y + v * math.sin(th) * dt, th + w * dt
        self.s = [x, y, th, v, w]
        msg = self.Odometry()
        now = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 10**9)
        msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(th / 2), math.cos(th / 2)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, w
        self.pub.publish(msg)


def test_realtime_path_with_a_real_driver_ends_at_the_goal(tmp_path):
    """bringup --no-plant, a path.file anchored at the robot, 50 Hz: the reference node ends
    the run once the driver's odometry is at the held end; the last command is zero."""
    from diffbot_interception.testing.rosgraph import Listener, start_bringup
    csv = tmp_path / 'route.csv'  # in the robot's frame: 1 m ahead, then a quarter turn left
    a = np.linspace(0.0, math.pi / 2, 20)
    pts = np.vstack([np.column_stack((np.linspace(0, 1, 10), np.zeros(10))),
                     np.column_stack((1 + 0.5 * np.sin(a[1:]), 0.5 - 0.5 * np.cos(a[1:])))])
    np.savetxt(csv, pts, delimiter=',', header='x,y', comments='')
    start = (0.5, -0.3, 0.4)
    end = np.array(start[:2]) + [[math.cos(0.4), -math.sin(0.4)], [math.sin(0.4), math.cos(0.4)]] @ pts[-1]
    domain = next_domain()
    lis = Listener(domain)
    driver = LagDriver(lis, start)
    proc = start_bringup(tmp_path / 'run', '--no-plant', '--no-record', '--startup-delay', '3',
                         '--controller', 'kanayama', '--strategy', 'reference', '--duration', '60',
                         '--set', 'scenario.trajectory=path', f'path.file={csv}', 'scenario.v_d=0.5',
                         'scenario.anchor=robot', 'scenario.dt_control=0.02', domain=domain)
    try:
        t0 = time.monotonic()
        while proc.poll() is None and time.monotonic() - t0 < 60.0:
            lis.spin_for(0.1)
        lis.spin_for(0.5)
    finally:
        if proc.poll() is None:  # SIGINT: bringup stops its nodes (a kill would orphan them)
            proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        lis.close()
    assert proc.returncode == 0, err + out
    assert time.monotonic() - t0 < 30.0, 'the run did not end at the goal'
    assert 'goal reached' in node_log(tmp_path / 'run', 'reference').read_text()
    assert math.hypot(*(np.array(driver.s[:2]) - end)) < 0.10
    assert driver.commands and driver.commands[-1] == (0.0, 0.0)  # the controller's final zero

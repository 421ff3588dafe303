"""The actual reference source, node by node, over Fast DDS (issue 11 "the real future", issue 10
item 4 "start pose").

The test process plays the rest of the graph: an external /reference stream (another node's:
a circle nowhere near the nodes' own built-in scenario), odometry, and later the plan such a
source may latch.  Expected values are the core's functions on what was sent.
"""
import math
import subprocess
import sys
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

from diffbot_interception.core.controllers import control, pack_controller
from diffbot_interception.core.params import dump_config, load_config
from diffbot_interception.core.reference import build_reference
from diffbot_interception.core.trajectories import (
    ANCHOR_THETA,
    ANCHOR_X,
    ANCHOR_Y,
    PATH_START,
    anchor_motion,
    reference_state,
)
from diffbot_interception.core.transform import PREDICTION, TANGENT, TRAJECTORY, pack_strategy, tracking_error
from diffbot_interception.testing.rosgraph import Listener, graph_env, next_domain
from diffbot_interception.wire.messages import fill_plan, fill_pose_twist, plan_of, posture, set_stamp

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
EPOCH = 100 * 10**9  #: [ns] the external stream starts at 100 s
DT = 10_000_000      #: [ns] its step


def start_node(tmp_path, name, cfg, domain):
    params = tmp_path / f'{name}.yaml'
    dump_config(cfg, params)
    log = open(tmp_path / f'{name}.log', 'wb')
    proc = subprocess.Popen([sys.executable, '-m', f'diffbot_interception.nodes.{name}_node',
                             '--ros-args', '--params-file', str(params)], stdout=log,
                            stderr=subprocess.STDOUT, env=graph_env(domain))
    proc.log_path = tmp_path / f'{name}.log'
    return proc


def stop(*procs):
    for p in procs:
        p.terminate()
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()


@pytest.fixture
def external(tmp_path):
    """error_transform and controller (lockstep pairing, trajectory prediction, HPTC with
    t_p = 3 s) fed by the test: yields (listener, cfg, errors {stamp: x_e, y_e, th_e},
    commands {stamp: v, w}, procs)."""
    domain = next_domain()
    cfg = load_config(None, {'ros.mode': 'lockstep', 'strategy.name': 'interception',
                             'strategy.prediction': 'trajectory', 'strategy.horizon': 0.5,
                             'controller.name': 'hptc', 'hptc.t_p': 3.0})
    procs = [start_node(tmp_path, n, cfg, domain) for n in ('error_transform', 'controller')]
    lis = Listener(domain)
    errors, commands = {}, {}
    stamp = lambda h: h.stamp.sec * 10**9 + h.stamp.nanosec  # noqa: E731 (a local callable kept short)
    outputs = [lis.node.create_subscription(PoseStamped, 'tracking_error', lambda m: errors.setdefault(
        stamp(m.header), posture(m)), 100),
        lis.node.create_subscription(TwistStamped, 'cmd_vel', lambda m: commands.setdefault(
            stamp(m.header), (m.twist.linear.x, m.twist.angular.z)), 100)]
    spinning = set()  # nodes past their start (kernels loaded): they publish /diagnostics
    lis.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: spinning.update(
        s.name for s in m.status), 10)
    lis.odom = lis.node.create_publisher(Odometry, 'odom', 100)
    lis.ref = lis.node.create_publisher(Odometry, 'reference', 100)
    lis.plan = lis.node.create_publisher(Float64MultiArray, 'reference_plan', LATCHED)
    assert lis.spin_for(30.0, until=lambda: lis.ref.get_subscription_count() >= 2 and
                        lis.odom.get_subscription_count() >= 1 and
                        all(sub.get_publisher_count() >= 1 for sub in outputs) and
                        {'error_transform', 'controller'} <= spinning), \
        f'the nodes never subscribed the fed topics, or their outputs never appeared ({spinning=})'
    lis.spin_for(0.5)  # our readers matched; the nodes' writers match them in their processes
    try:
        yield lis, cfg, errors, commands, procs
    finally:
        stop(*procs)
        lis.close()


def circle_tp():
    """Another node's reference: a circle of radius 1.25 m far from the built-in scenario."""
    cfg = load_config(None, {'scenario.trajectory': 'circle', 'scenario.v_d': 0.5,
                             'scenario.w_d': 0.4, 'scenario.ref_x0': 10.0,
                             'scenario.ref_y0': -5.0, 'scenario.ref_theta0': 0.3})
    return build_reference(cfg).tp


def send(lis, k, tp, errors):
    """Reference and odometry of step k (robot 5 cm left of the reference, turned 0.1 rad)."""
    t_ns = EPOCH + k * DT
    x, y, th, v, w = reference_state(tp, k * DT * 1e-9)[:5]
    robot = (x - 0.05 * math.sin(th), y + 0.05 * math.cos(th), th + 0.1)
    for pub, pose, twist in ((lis.ref, (x, y, th), (v, w)), (lis.odom, robot, (v, 0.0))):
        msg = Odometry()
        set_stamp(msg.header, t_ns, 'odom')
        fill_pose_twist(msg, *pose, *twist)
        pub.publish(msg)
    assert lis.spin_for(5.0, until=lambda: t_ns in errors), f'no tracking error for stamp {t_ns}'
    return t_ns, robot, (x, y, th, v, w)


def test_prediction_and_hptc_time_follow_an_external_reference(external):
    lis, cfg, errors, commands, procs = external
    tp = circle_tp()
    sp, cp = pack_strategy(cfg.strategy), pack_controller(cfg)
    own = build_reference(cfg).tp  # what the nodes used to predict from: their own scenario
    sent = [send(lis, k, tp, errors) for k in range(20)]
    plan = Float64MultiArray()
    fill_plan(plan, tp, EPOCH)  # now the source latches its plan
    lis.plan.publish(plan)
    lis.spin_for(2.0)
    sent += [send(lis, k, tp, errors) for k in range(20, 40)]
    assert lis.spin_for(3.0, until=lambda: all(s[0] in commands for s in sent)), \
        'not every sent step was answered by a command'
    for k, (t_ns, robot, ref) in enumerate(sent):
        t = k * DT * 1e-9
        sp[PREDICTION] = TANGENT if k < 20 else TRAJECTORY
        expected = tracking_error(sp, tp, t, *robot, *ref[:4])[:3]
        assert errors[t_ns] == pytest.approx(expected, abs=1e-12), k
        stale = tracking_error(pack_strategy(cfg.strategy), own, t_ns * 1e-9, *robot, *ref[:4])[2]
        assert abs(stale - expected[2]) > 0.05  # the old prediction would be far off
        v, w = control(t, *errors[t_ns], ref[3], ref[4], cp)[:2]  # HPTC's t since the stream began
        assert commands[t_ns] == pytest.approx((v, w), rel=1e-12, abs=1e-12), k
    tangent = np.array([errors[s[0]][2] for s in sent[20:]])
    sp[PREDICTION] = TANGENT
    as_tangent = np.array([tracking_error(sp, tp, k * DT * 1e-9, *s[1], *s[2][:4])[2]
                           for k, s in enumerate(sent[20:], start=20)])
    assert np.abs(tangent - as_tangent).min() > 0.05  # the plan's future did change theta_e
    log = procs[0].log_path.read_text()
    assert log.count('publishes no /reference_plan') == 1 and 'the future of /reference_plan' in log


@pytest.mark.parametrize('trajectory', ['circle', 'path'])
def test_anchor_robot_starts_the_reference_at_the_first_odometry(tmp_path, trajectory):
    """realtime, scenario.anchor robot: the reference starts at the robot's /odom pose at t = 0,
    turned with its heading, and every /reference is the latched plan at its stamp."""
    domain = next_domain()
    over = {'ros.mode': 'realtime', 'scenario.anchor': 'robot', 'scenario.trajectory': trajectory,
            'scenario.v_d': 0.5, 'scenario.w_d': 0.5, 'scenario.dt_control': 0.02,
            'ros.start_time': time.time() + 4.0}
    if trajectory == 'path':
        csv = tmp_path / 'route.csv'  # 1 m ahead, then a quarter turn left, in the robot's frame
        a = np.linspace(0.0, math.pi / 2, 20)
        pts = np.vstack([np.column_stack((np.linspace(0, 1, 10), np.zeros(10))),
                         np.column_stack((1 + np.sin(a[1:]), 1 - np.cos(a[1:])))])
        np.savetxt(csv, pts, delimiter=',', header='x,y', comments='')
        over['path.file'] = str(csv)
    cfg = load_config(None, over)
    proc = start_node(tmp_path, 'reference', cfg, domain)
    lis = Listener(domain)
    refs, plans = [], []
    lis.node.create_subscription(Odometry, 'reference', refs.append, 100)
    lis.node.create_subscription(Float64MultiArray, 'reference_plan', plans.append, LATCHED)
    odom = lis.node.create_publisher(Odometry, 'odom', 100)
    robot = (1.0, -2.0, 0.7)
    try:
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and len(refs) < 20:
            msg = Odometry()
            set_stamp(msg.header, time.time_ns(), 'odom')
            fill_pose_twist(msg, *robot, 0.0, 0.0)
            odom.publish(msg)
            lis.spin_for(0.02)
    finally:
        stop(proc)
        lis.close()
    assert len(refs) >= 20 and len(plans) == 1, proc.log_path.read_text()
    tp, epoch = plan_of(plans[0])
    assert epoch >= int(cfg.ros.start_time * 1e9) - 1000
    start = reference_state(tp, 0.0)
    assert start[:2] == pytest.approx(robot[:2], abs=1e-9)
    assert math.remainder(start[2] - robot[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    free = build_reference(cfg).tp  # the same reference unanchored
    motion = anchor_motion(reference_state(free, 0.0)[:3], robot)
    assert tuple(tp[[ANCHOR_X, ANCHOR_Y, ANCHOR_THETA]]) == pytest.approx(motion, abs=1e-9)
    assert np.array_equal(tp[PATH_START:], free[PATH_START:])  # the shape itself is unchanged
    for m in refs:
        t = (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec - epoch) * 1e-9
        assert t >= 0.0
        x, y = reference_state(tp, t)[:2]
        assert (m.pose.pose.position.x, m.pose.pose.position.y) == pytest.approx((x, y), abs=1e-12)
    first = refs[0].pose.pose.position
    assert math.hypot(first.x - robot[0], first.y - robot[1]) < 0.5 * 0.05  # within a period

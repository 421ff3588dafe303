"""See it and change it live: runtime parameters, /diagnostics and /markers of a lockstep graph.

bringup starts the real graph (separate processes over Fast DDS); the test process sets
parameters with rclpy's AsyncParameterClient (the SetParameters service that
``ros2 param set`` calls) while it runs, then reads the bag back with mcap_ros2.  In
lockstep every recorded sample is recomputed with the core's kernels from the recorded
inputs: the samples before the logged switch equal the old parameters', those from it
on the new ones', to round-off, for the controller, the error transform and the plant.
"""
import re

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from diffbot_interception.core.controllers import control, limit_command, pack_controller, pack_limits
from diffbot_interception.core.driver import drive_interval, history_length, pack_driver
from diffbot_interception.core.dynamics import pack_dynamics, pack_perturbation, pack_robot
from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.core.timebase import Timing
from diffbot_interception.core.trajectories import pack_trajectory
from diffbot_interception.core.transform import pack_strategy, strategy_aim, tracking_error, wrap_angle
from diffbot_interception.testing.livegraph import NEW_GAINS, call, event_stamp, series, statuses, switch_time
from diffbot_interception.testing.rosgraph import Listener, next_domain, start_bringup
from diffbot_interception.wire.messages import pose_twist, posture, stamp_ns, twist_of, yaw_from_quaternion

NODES = ('controller', 'error_transform', 'plant', 'reference', 'recorder')
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
NEW_PHI, NEW_HORIZON, NEW_K_V = 0.8, 0.6, 20.0


def _set_live(lis, clients):
    """The changes of the lockstep test, each with its client; returns their results."""
    futures = {
        'together': clients['controller'].set_parameters([
            Parameter('fosmc.gains.interception', value=NEW_GAINS), Parameter('fosmc.phi', value=NEW_PHI)]),
        'bad': clients['controller'].set_parameters(
            [Parameter('fosmc.gains.interception', value=[1.0, -2.0])]),
        'read_only': clients['controller'].set_parameters([Parameter('controller.name', value='hptc')]),
        'horizon': clients['error_transform'].set_parameters(
            [Parameter('strategy.horizon', value=NEW_HORIZON)]),
        'k_v': clients['plant'].set_parameters([Parameter('dynamics.k_v', value=NEW_K_V)]),
    }
    return {name: call(lis, f) for name, f in futures.items()}


@pytest.fixture(scope='module')
def lockstep_live(tmp_path_factory):
    """A 3 s lockstep run (interception, FOSMC) changed live at t >= 0.5 s."""
    out = tmp_path_factory.mktemp('live') / 'run'
    domain = next_domain()
    proc = start_bringup(out, '--processes', '--duration', '3', domain=domain)  # a log per node
    lis = Listener(domain)
    try:
        clock = []
        lis.node.create_subscription(Clock, '/clock', lambda m: clock.append(stamp_ns(m.clock)),
                                     BEST_EFFORT)
        clients = {n: AsyncParameterClient(lis.node, n) for n in ('controller', 'error_transform', 'plant')}
        assert all(c.wait_for_services(30.0) for c in clients.values()), 'no parameter services'
        lis.spin_for(60.0, until=lambda: clock and clock[-1] >= 500_000_000)
        assert clock and clock[-1] >= 500_000_000, 'the graph did not start'
        results = _set_live(lis, clients)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
        lis.close()
    assert proc.returncode == 0, stderr + stdout
    return out, results, stdout


def test_live_changes_are_accepted_refused_with_reasons_and_logged(lockstep_live):
    out, results, _ = lockstep_live
    assert [r.successful for r in results['together']] == [True, True]
    bad = results['bad'][0]
    assert not bad.successful
    assert "'fosmc.gains.interception'" in bad.reason and '[0, 1e+06]' in bad.reason, bad.reason
    ro = results['read_only'][0]
    assert not ro.successful and 'read-only' in ro.reason and 'controller.name' in ro.reason
    assert results['horizon'][0].successful and results['k_v'][0].successful
    # the two parameters of one call apply from one sample: one log line names both
    _, text = switch_time(out, 'controller')
    assert text == 'fosmc.gains.interception = (20.0, 40.0), fosmc.phi = 0.8'


def _assert_one_switch(name, steps, k_switch, old, new, actual, tol):
    """Samples before k_switch match ``old`` and not ``new``, from k_switch on ``new``.

    old, new, actual: (n, m) arrays per sample; samples where old and new do not differ
    by more than 100 tol cannot tell and are not counted.
    """
    differ = np.abs(old - new).max(axis=1) > 100 * tol
    match_old = np.abs(actual - old).max(axis=1) <= tol
    match_new = np.abs(actual - new).max(axis=1) <= tol
    before, after = steps < k_switch, steps >= k_switch
    assert match_old[before].all(), f'{name}: sample {steps[before][~match_old[before]][:3]} is not old'
    assert match_new[after].all(), f'{name}: sample {steps[after][~match_new[after]][:3]} is not new'
    assert (differ & before).sum() > 100 and (differ & after).sum() > 100, name


def test_lockstep_commands_switch_gains_at_the_logged_sample(lockstep_live):
    out, _, _ = lockstep_live
    cfg = load_config(out / 'params.yaml')
    t_sw, _ = switch_time(out, 'controller')
    k_sw = round(t_sw / cfg.scenario.dt_control)
    errs, refs, cmds = (series(out / 'bag', t) for t in ('/tracking_error', '/reference', '/cmd_vel'))
    stamps = sorted(cmds)[:-1]  # the last stamp also carries the final zero
    dt = cfg.scenario.dt_control
    packs = [(pack_controller(c), pack_limits(c.limits)) for c in (cfg, cfg.replace(**{
        'fosmc.gains.interception': NEW_GAINS, 'fosmc.phi': NEW_PHI}))]
    rows, prev = {0: [], 1: []}, (0.0, 0.0)
    actual = []
    for s in stamps:
        e, r = posture(errs[s]), twist_of(refs[s].twist.twist)
        for i, (cp, lp) in enumerate(packs):
            v, w, _ = control(s * 1e-9, *e, *r, cp)
            rows[i].append(limit_command(v, w, *prev, dt, lp)[:2])
        prev = twist_of(cmds[s])
        actual.append(prev)
    steps = np.rint(np.array(stamps) / (dt * 1e9)).astype(int)
    # the set request came when the controller's sim time was t_e (the event's stamp): the
    # switch is the next sample it computes, t_e or t_e+1 (t_e+2 if the error of t_e+1
    # overtook its /clock)
    k_event = round(event_stamp(out / 'bag', '/controller') / (dt * 1e9))
    assert 0 <= k_sw - k_event <= 2, (k_event, k_sw)
    _assert_one_switch('controller', steps, k_sw, np.array(rows[0]), np.array(rows[1]),
                       np.array(actual), 1e-12)


def test_lockstep_error_transform_and_plant_switch_at_the_logged_sample(lockstep_live):
    out, _, _ = lockstep_live
    cfg = load_config(out / 'params.yaml')
    timing = Timing.of(cfg.scenario)
    odom, refs, errs = (series(out / 'bag', t) for t in ('/odom', '/reference', '/tracking_error'))
    wheels, cmds = series(out / 'bag', '/wheel_states'), series(out / 'bag', '/cmd_vel')
    stamps = sorted(odom)
    steps = np.rint(np.array(stamps) / timing.dtc_ns).astype(int)
    tp = pack_trajectory(cfg.scenario)
    sps = [pack_strategy(c.strategy) for c in (cfg, cfg.replace(**{'strategy.horizon': NEW_HORIZON}))]
    rows = {0: [], 1: []}
    for s in stamps:
        p, r = pose_twist(odom[s]), pose_twist(refs[s])
        for i, sp in enumerate(sps):
            rows[i].append(tracking_error(sp, tp, s * 1e-9, *p[:3], *r[:4])[:3])
    actual = np.array([posture(errs[s]) for s in stamps])
    for i in (0, 1):  # heading through the message's quaternion: compare wrapped
        rows[i] = np.array(rows[i])
        rows[i][:, 2] = actual[:, 2] + [wrap_angle(a - b) for a, b in zip(rows[i][:, 2], actual[:, 2])]
    t_et, _ = switch_time(out, 'error_transform')
    k_et = round(t_et / cfg.scenario.dt_control)
    assert 0 <= k_et - round(event_stamp(out / 'bag', '/error_transform') / timing.dtc_ns) <= 2
    _assert_one_switch('error_transform', steps, k_et, rows[0], rows[1], actual, 1e-12)
    rp_nom, rp_true = pack_robot(cfg.robot), pack_robot(cfg.robot, cfg.plant.mass_scale, cfg.plant.inertia_scale)
    qp = pack_perturbation(cfg.perturbation)
    pp = pack_driver(cfg.plant, cfg.sensing, cfg.scenario.dt_plant)
    hist = np.zeros((history_length(pp, timing.n_sub), 2))  # no delay here: unused
    dps = [pack_dynamics(c.dynamics) for c in (cfg, cfg.replace(**{'dynamics.k_v': NEW_K_V}))]
    rows = {0: [], 1: []}
    for s in stamps[:-1]:
        x, y, th, v, w = pose_twist(odom[s])
        (v_c, w_c), phi = twist_of(cmds[s]), wheels[s].position
        for i, dp in enumerate(dps):
            rows[i].append(drive_interval(x, y, th, v, w, phi[0], phi[1], v_c, w_c, hist,
                                          s // timing.dtp_ns, timing.n_sub, timing.n_sub, s,
                                          timing.dtp_ns, rp_nom, rp_true, dp, qp, pp)[:5])
    actual = np.array([pose_twist(odom[s]) for s in stamps[1:]])
    t_pl, _ = switch_time(out, 'plant')
    _assert_one_switch('plant', steps[:-1], round(t_pl / cfg.scenario.dt_control), np.array(rows[0]),
                       np.array(rows[1]), actual, 1e-9)


def test_lockstep_graph_equals_the_simulator_until_the_first_change(lockstep_live):
    out, _, _ = lockstep_live
    cfg = load_config(out / 'params.yaml')
    first = min(switch_time(out, n)[0] for n in ('controller', 'error_transform', 'plant'))
    k = round(first / cfg.scenario.dt_control)
    assert k > 400  # the changes came at t >= 0.5 s
    sim = simulate(cfg)
    odom = series(out / 'bag', '/odom')
    got = np.array([pose_twist(odom[s]) for s in sorted(odom)[:k + 1]])
    diff = np.abs(got - sim.state[0, :k + 1])
    diff[:, 2] = [abs(wrap_angle(a)) for a in got[:, 2] - sim.state[0, :k + 1, 2]]
    assert diff.max() < 1e-9


def test_parameter_events_of_the_changes_are_in_the_bag(lockstep_live):
    out, _, _ = lockstep_live
    changed = {}
    for m in read_ros2_messages(str(out / 'bag' / 'bag_0.mcap'), topics=['/parameter_events']):
        for p in m.ros_msg.changed_parameters:
            changed.setdefault(m.ros_msg.node, []).append(p.name)
    assert changed == {'/controller': ['fosmc.gains.interception', 'fosmc.phi'],
                       '/error_transform': ['strategy.horizon'], '/plant': ['dynamics.k_v']}


def test_every_node_reports_diagnostics_once_a_second(lockstep_live):
    out, _, stdout = lockstep_live
    got = statuses(out / 'bag')
    assert {s[0] for s in got} == set(NODES)
    assert all(s[1] in (0, 1, 2) and s[2] for s in got)
    ctl = [s for s in got if s[0] == 'controller']
    running = [s for s in ctl if float(s[3]['/tracking_error in [Hz]']) > 50.0]
    assert running and all(float(s[3]['/cmd_vel out [Hz]']) > 50.0 for s in running)
    assert ctl[-1][3]['parameter changes applied'] == '1'
    assert ctl[-1][3]['parameter sets refused'] == '2'  # the bad value and the read-only one
    rec = [s for s in got if s[0] == 'recorder']
    assert int(rec[-1][3]['messages written']) > 1000 and int(rec[-1][3]['bytes']) > 10_000
    assert rec[-1][3]['write errors'] == '0'
    assert re.search(r'bringup: .*diagnostics (OK|WARN|ERROR)', stdout), stdout


def test_markers_show_the_kernels_aim_at_the_odom_pose(lockstep_live):
    out, _, _ = lockstep_live
    cfg = load_config(out / 'params.yaml')
    odom, refs = series(out / 'bag', '/odom'), series(out / 'bag', '/reference')
    t_et, _ = switch_time(out, 'error_transform')
    msgs = [m.ros_msg for m in read_ros2_messages(str(out / 'bag' / 'bag_0.mcap'), topics=['/markers'])]
    assert len(msgs) == pytest.approx(cfg.scenario.duration * cfg.ros.viz_rate, abs=2)
    tp = pack_trajectory(cfg.scenario)
    for array in msgs:
        p_vr, arrow, box = array.markers
        s = stamp_ns(p_vr.header.stamp)
        horizon = NEW_HORIZON if s * 1e-9 >= t_et else cfg.strategy.horizon
        sp = pack_strategy(cfg.replace(**{'strategy.horizon': horizon}).strategy)
        x, y, th = pose_twist(odom[s])[:3]
        x_vr, y_vr, th_d = strategy_aim(sp, tp, s * 1e-9, x, y, *pose_twist(refs[s])[:4])
        assert (p_vr.pose.position.x, p_vr.pose.position.y) == (x_vr, y_vr)
        assert (arrow.pose.position.x, arrow.pose.position.y) == (x, y)
        assert abs(wrap_angle(yaw_from_quaternion(arrow.pose.orientation) - th_d)) < 1e-12
        assert (box.pose.position.x, box.pose.position.y) == (x, y)
        assert abs(wrap_angle(yaw_from_quaternion(box.pose.orientation) - th)) < 1e-12
        assert (box.scale.x, box.scale.y) == tuple(cfg.ros.footprint)
        assert {m.header.frame_id for m in array.markers} == {cfg.ros.odom_frame}

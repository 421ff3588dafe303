"""Runtime parameters and /diagnostics of a realtime graph (wall-clock timers everywhere).

bringup starts the graph; at scenario t = 3 s the test changes the controller's gains
with rclpy's AsyncParameterClient.  Every recorded command that the old and the new gains
would make differently is matched to the tracking error it was computed from: all before
one switch time are the old gains', all after it the new ones', and the switch lies
between the request and its answer.
"""
import math
import time

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import TwistStamped
from mcap_ros2.reader import read_ros2_messages
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from diffbot_interception.core.controllers import control, pack_controller
from diffbot_interception.core.params import load_config
from diffbot_interception.testing.livegraph import NEW_GAINS, call, series, statuses, switch_time
from diffbot_interception.testing.rosgraph import Listener, next_domain, start_bringup
from diffbot_interception.wire.messages import posture, stamp_ns, twist_of

#: non-zero commands (at 200 Hz) heard before the gains change: the test asks > 100 of each
OLD_COMMANDS = 200


@pytest.fixture(scope='module')
def realtime_live(tmp_path_factory):
    """A 5 s realtime run (reference strategy, FOSMC at 200 Hz) whose gains change at ~3 s."""
    out = tmp_path_factory.mktemp('live_rt') / 'run'
    domain = next_domain()
    proc = start_bringup(out, '--processes', '--mode', 'realtime', '--duration', '5', '--strategy',
                         'reference',
                         '--set', 'scenario.dt_control=0.005', 'perturbation.enabled=false',
                         '--startup-delay', '3', domain=domain)
    lis = Listener(domain)
    try:
        client = AsyncParameterClient(lis.node, 'controller')
        assert client.wait_for_services(30.0), 'no parameter services'
        start = yaml.safe_load((out / 'params.yaml').read_text())['/**']['ros__parameters']['ros']['start_time']
        # at 3 s: the first commands came up to 1.7 s after t = 0 once the nodes were managed
        # (lifecycle services: more endpoints to discover in the 3 s startup delay), and 2.7 s
        # after it beside another test's load (69 old-gain commands, not > 100): so also not
        # before OLD_COMMANDS non-zero commands were heard here, but no later than 4.2 s (the
        # new gains then still have 0.8 s, 160 commands at 200 Hz)
        moving = []
        lis.node.create_subscription(TwistStamped, 'cmd_vel', lambda m: moving.append(
            m.twist.linear.x != 0.0 or m.twist.angular.z != 0.0), 100)
        while proc.poll() is None and time.time() < start + 4.2 and (
                time.time() < start + 3.0 or sum(moving) < OLD_COMMANDS):
            lis.spin_for(0.05)
        t_req = time.time()
        good = call(lis, client.set_parameters([Parameter('fosmc.gains.reference', value=NEW_GAINS)]))
        t_resp = time.time()
        bad = call(lis, client.set_parameters([Parameter('limits.v_max', value=-1.0)]))
        ro = call(lis, client.set_parameters([Parameter('scenario.dt_control', value=0.01)]))
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
        lis.close()
    assert proc.returncode == 0, stderr + stdout
    return out, (good, bad, ro), (t_req - start, t_resp - start), start


def test_realtime_gain_change_acts_from_the_next_command(realtime_live):
    out, (good, bad, ro), (t_req, t_resp), start = realtime_live
    assert good[0].successful
    assert not bad[0].successful and "'limits.v_max'" in bad[0].reason and 'NaN' in bad[0].reason
    assert not ro[0].successful and 'read-only' in ro[0].reason
    t_sw, text = switch_time(out, 'controller')
    assert text == 'fosmc.gains.reference = (20.0, 40.0)'
    assert t_req - 0.01 <= t_sw <= t_resp + 0.05, (t_req, t_sw, t_resp)
    cfg = load_config(out / 'params.yaml')
    cps = [pack_controller(c) for c in (cfg, cfg.replace(**{'fosmc.gains.reference': NEW_GAINS}))]
    errs = series(out / 'bag', '/tracking_error')
    v_r, w_r = cfg.scenario.v_d, cfg.scenario.w_d  # the circle's constant twist, as /reference
    err_stamps = np.array(sorted(errs))
    labels = []  # (command stamp [s], 0 old / 1 new) of each command that tells them apart
    for m in read_ros2_messages(str(out / 'bag' / 'bag_0.mcap'), topics=['/cmd_vel']):
        c_ns, cmd = stamp_ns(m.ros_msg.header.stamp), np.array(twist_of(m.ros_msg))
        if not cmd.any():
            continue  # watchdog or final zero
        lo, hi = np.searchsorted(err_stamps, [c_ns - 50_000_000, c_ns], side='right')
        for s in err_stamps[lo:hi][::-1]:  # the triggering error is among the latest ones
            expect = [np.array(control(s * 1e-9 - start, *posture(errs[s]), v_r, w_r, cp)[:2])
                      for cp in cps]
            ok = [np.abs(cmd - e).max() <= 1e-9 * (1 + np.abs(e).max()) for e in expect]
            if ok[0] != ok[1]:
                labels.append((c_ns * 1e-9 - start, ok.index(True)))
                break
    olds = [t for t, lab in labels if lab == 0]
    news = [t for t, lab in labels if lab == 1]
    assert len(olds) > 100 and len(news) > 100, (len(olds), len(news))
    assert max(olds) < min(news), 'old and new gains interleave'
    assert t_req - 0.01 <= min(news) and max(olds) <= t_resp + 0.05


def test_realtime_diagnostics_show_the_input_rates(realtime_live):
    out, _, _, _ = realtime_live
    ctl = [s for s in statuses(out / 'bag') if s[0] == 'controller']
    rates = [float(s[3]['/tracking_error in [Hz]']) for s in ctl]
    assert max(rates) == pytest.approx(200.0, rel=0.25), rates  # odom at 1/dt_control
    assert math.isfinite(sum(rates))

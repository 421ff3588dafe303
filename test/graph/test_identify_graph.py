"""Record, identify, tune, deploy: ``bringup --no-plant --excite`` against a stand-in driver.

The stand-in (standin.py) is its own robot: a queue delay, a velocity limit on v,
an acceleration limit on omega and a ZOH first-order lag on a 1 ms grid, 100 Hz odometry
with noise, over Fast DDS in a ROS domain of its own (claimed by this test process through
``diffbot_interception.testing.domains``, a lock file per id, and found quiet).  bringup
records the excitation; the bag is read back with mcap_ros2 (an independent decoder) and
fitted by ``diffbot identify`` as a subprocess; the acceptance test of issue 13 runs the
``diffbot tune`` command identify prints and deploys the result on the stand-in with
``bringup --no-plant --config tuned.yaml``, beside the paper's gains.
"""
import math
import shlex
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from diffbot_interception.bag.reader import iter_raw
from diffbot_interception.bag.writer import BagWriter
from diffbot_interception.core.params import load_config
from diffbot_interception.identification.profile import read_identified
from diffbot_interception.testing import standin
from diffbot_interception.testing.robotgraph import (
    README_EXCITE,
    README_IDENTIFY,
    decoded,
    diffbot,
    path_error_after,
    quiet_domain,
    start_standin,
    stop,
)
from diffbot_interception.testing.rosgraph import Listener, graph_env, run_bringup
from diffbot_interception.wire.bag_messages import deserialize

DURATION, V_MAX, W_MAX, RATE = 20.0, 0.5, 1.5, 50.0  # the excitation [s, m/s, rad/s, Hz]
DEPLOY, SETTLE = 8.0, 4.0  # the deployed runs' duration, the path error from then on [s]
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def excited(excitation):
    """The run directory and bringup's output of one excitation of the stand-in: the
    README's command (test/graph/conftest.py), whose values are this file's constants."""
    args = README_EXCITE
    assert (float(args[args.index('--duration') + 1]), float(args[args.index('--v-max') + 1]),
            float(args[args.index('--w-max') + 1])) == (DURATION, V_MAX, W_MAX)
    return excitation


def test_bringup_excite_records_the_bag_and_says_what_next(excited):
    run_dir, out = excited
    bag = run_dir / 'bag'
    assert f'bringup: bag {bag} (/cmd_vel ' in out
    assert f'bringup: next: diffbot identify {bag} --out robot.yaml' in out
    assert sorted(p.name for p in (run_dir / 'logs').iterdir()) == ['excite.log', 'recorder.log']
    # finished although the driver never stopped publishing /odom (the recorder's drain ends)
    assert (bag / 'metadata.yaml').exists(), (run_dir / 'logs' / 'recorder.log').read_text()
    cmd = decoded(bag, '/cmd_vel')
    v = np.array([m.twist.linear.x for _, m in cmd])
    w = np.array([m.twist.angular.z for _, m in cmd])
    assert DURATION * RATE * 0.95 <= len(cmd) <= DURATION * RATE + 2  # the profile, once
    assert np.max(np.abs(v)) == pytest.approx(V_MAX) and np.max(np.abs(w)) == pytest.approx(W_MAX)
    assert not np.any((v != 0.0) & (w != 0.0))
    assert v[-1] == 0.0 and w[-1] == 0.0 and v[0] == 0.0
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in cmd])
    assert stamps[-2] - stamps[0] == pytest.approx(DURATION, abs=0.1)  # in real time
    odom = decoded(bag, '/odom')
    assert len(odom) >= standin.ODOM_RATE * DURATION


@pytest.fixture(scope='module')
def identified(excited, identification):
    """(CompletedProcess, wall time [s], robot.yaml) of ``diffbot identify`` on the bag."""
    run_dir, _ = excited
    args = README_IDENTIFY  # the README's command (test/graph/conftest.py), as this file asks
    assert float(args[args.index('--cmd-timeout') + 1]) == standin.TIMEOUT
    proc, wall, robot = identification
    assert robot == run_dir / 'robot.yaml'
    print(f'\ndiffbot identify on a {DURATION:g} s bag: {wall:.1f} s wall (subprocess)')
    return proc, wall, robot


def test_identify_fits_the_standin(excited, identified):
    run_dir, _ = excited
    proc, _, _ = identified
    assert proc.returncode == 0, proc.stderr
    assert '/cmd_vel: ' in proc.stdout and 'TwistStamped], times from the header stamps' in \
        proc.stdout
    flat = read_identified(run_dir / 'robot.yaml')
    (tau_v, v_lim, _), (tau_w, _, alpha_lim) = standin.TRUTH['v'], standin.TRUTH['w']
    assert flat['plant.model'] == 'velocity_lag'
    assert flat['plant.tau_v'] == pytest.approx(tau_v, rel=0.2)
    assert flat['plant.tau_w'] == pytest.approx(tau_w, rel=0.2)
    assert abs(flat['plant.delay'] - standin.DELAY) < 0.02  # plus the DDS latency
    assert flat['plant.v_max'] == pytest.approx(v_lim, rel=0.05)
    assert flat['plant.alpha_max'] == pytest.approx(alpha_lim, rel=0.2)
    assert math.isnan(flat['plant.w_max']) and math.isnan(flat['plant.a_max'])
    assert flat['sensing.noise_xy'] == pytest.approx(standin.NOISE['xy'], rel=0.3)
    assert flat['sensing.noise_theta'] == pytest.approx(standin.NOISE['theta'], rel=0.3)
    cfg = load_config(run_dir / 'robot.yaml')  # the whole file loads as it is
    assert cfg.plant.tau_v == flat['plant.tau_v'] and cfg.scenario.anchor == 'robot'
    assert cfg.scenario.dt_control == pytest.approx(1.0 / standin.ODOM_RATE)
    assert cfg.limits.v_max == pytest.approx(0.9 * flat['plant.v_max'])
    assert cfg.limits.alpha_max == pytest.approx(0.9 * flat['plant.alpha_max'])
    assert cfg.ros.cmd_vel_stamped is True and cfg.ros.cmd_vel_timeout == standin.TIMEOUT
    assert (run_dir / 'robot_fit.png').read_bytes().startswith(PNG_MAGIC)


def test_tuned_for_the_identified_robot_it_tracks_where_the_papers_gains_do_not(
        excited, identified, paper_yaml):
    """Issue 13's acceptance: excite -> identify -> tune -> bringup --no-plant --config
    tuned.yaml with the stand-in; the path error after SETTLE s, from the bags."""
    run_dir, _ = excited
    ident, ident_wall, robot = identified
    assert ident.returncode == 0, ident.stderr
    tuned = run_dir / 'tuned.yaml'
    command = next(ln for ln in ident.stdout.splitlines() if ln.startswith('next: diffbot tune'))
    args = shlex.split(command[len('next: diffbot '):])  # what identify tells the user to run
    args[args.index('--out') + 1] = str(tuned)
    tune, tune_wall = diffbot(*args)
    print(f'identify {ident_wall:.1f} s + tune {tune_wall:.1f} s = '
          f'{ident_wall + tune_wall:.1f} s wall (subprocesses)')
    assert tune.returncode == 0, tune.stderr
    assert ident_wall + tune_wall < 60.0
    assert f'on the robot: bringup --no-plant --config {tuned}' in tune.stdout
    cfg, paper = load_config(tuned), load_config(paper_yaml)
    assert cfg.plant == load_config(robot).plant and cfg.limits == load_config(robot).limits
    g1, g2 = paper.fosmc.gains_interception
    # per-axis clipping, as when this test was written: with the curvature kept (the
    # envelope's default since issue 21) the paper's gains chatter less on this robot
    # (path error 0.044 m instead of > 0.1), which is the envelope's doing, not the tune's;
    # and on the clock, as the tune is (the profile's time scaling lets the reference wait for
    # the paper's chattering gains: 0.081 m instead of > 0.1, the scaling's doing, not theirs)
    axis = ('limits.saturation=per_axis', 'scenario.lag_slow=0')
    runs = {'tuned': ('--set', *axis), 'paper': ('--set', f'fosmc.gains.interception=[{g1},{g2}]',
                                                 f'strategy.horizon={paper.strategy.horizon}', *axis)}
    domain = quiet_domain()
    driver = start_standin(run_dir, domain, '--seed', '4')
    try:
        for name, extra in runs.items():  # one driver: each run starts where the robot stands
            proc = run_bringup(run_dir / name, '--no-plant', '--config', tuned, '--duration',
                               DEPLOY, '--startup-delay', '3', '--no-figures', *extra,
                               domain=domain, timeout=120)
            assert proc.returncode == 0, proc.stdout + proc.stderr
            assert 'no command limits' not in proc.stdout + proc.stderr
    finally:
        stop(*driver)
    error = {name: path_error_after(run_dir / name / 'bag', SETTLE) for name in runs}
    print('path error after %g s [m]: ' % SETTLE + '; '.join(
        f'{n} max {e.max():.4f} mean {e.mean():.4f}' for n, e in error.items()))
    assert error['tuned'].max() < 0.05
    assert error['paper'].max() > 0.1 and error['paper'].mean() > 5 * error['tuned'].mean()
    cmd = np.array([(m.twist.linear.x, m.twist.angular.z)
                    for _, m in decoded(run_dir / 'tuned' / 'bag', '/cmd_vel')])
    assert np.abs(cmd[:, 0]).max() <= cfg.limits.v_max + 1e-9
    assert np.abs(cmd[:, 1]).max() <= cfg.limits.w_max + 1e-9


def rewrite(src, dst, cmd_of):
    """A copy of a bag whose /cmd_vel messages are ``cmd_of(msg)`` (same log times)."""
    with BagWriter(dst) as writer:
        for raw in iter_raw(src, ('/cmd_vel', '/odom')):
            msg = deserialize(raw.type, raw.data)  # rclpy's message objects: the writer's input
            writer.write_msg(raw.topic, cmd_of(msg) if raw.topic == '/cmd_vel' else msg,
                             raw.log_time_ns, raw.publish_time_ns)
    return dst


def as_twist(msg, v=None):
    from geometry_msgs.msg import Twist
    out = Twist()
    out.linear.x = msg.twist.linear.x if v is None else v
    out.angular.z = msg.twist.angular.z if v is None else 0.0
    return out


def test_twist_commands_on_the_log_time_identify_too(excited):
    """The same recording as a Twist-publishing teleop gives it: no header, receive times."""
    run_dir, _ = excited
    bag = rewrite(run_dir / 'bag', run_dir / 'twist_bag', as_twist)
    proc, _ = diffbot('identify', bag, '--out', run_dir / 'twist.yaml')
    assert proc.returncode == 0, proc.stderr
    assert "geometry_msgs/msg/Twist], times from the log time (the recorder's receive time)" \
        in proc.stdout
    flat = read_identified(run_dir / 'twist.yaml')
    assert flat['plant.tau_v'] == pytest.approx(standin.TRUTH['v'][0], rel=0.2)
    assert flat['plant.tau_w'] == pytest.approx(standin.TRUTH['w'][0], rel=0.2)
    assert flat['ros.cmd_vel_stamped'] is False


def test_constant_commands_are_refused_saying_what_to_drive(excited):
    run_dir, _ = excited
    bag = rewrite(run_dir / 'bag', run_dir / 'constant_bag', lambda m: as_twist(m, v=0.2))
    proc, _ = diffbot('identify', bag, '--out', run_dir / 'constant.yaml')
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr
    assert proc.stderr.count('\n') == 1
    assert 'too little excitation: constant commands only; drive steps in v of at least ' \
           '0.1 m/s and in omega of at least 0.3 rad/s' in proc.stderr
    assert not (run_dir / 'constant.yaml').exists()


def test_excite_node_alone_twist_and_a_zero_on_sigterm(tmp_path):
    """Twist per ros.cmd_vel_stamped, waits for its subscriber, zero when stopped early."""
    from geometry_msgs.msg import Twist
    domain = quiet_domain()
    lis = Listener(domain)
    got = []
    lis.node.create_subscription(Twist, 'cmd_vel', got.append, 50)
    log = open(tmp_path / 'excite.log', 'w')
    proc = subprocess.Popen([sys.executable, '-m', 'diffbot_interception.nodes.excite_node',
                             '--duration', '12', '--v-max', '0.4', '--w-max', '1.2',
                             '--ros-args', '-p', 'ros.cmd_vel_stamped:=false'],
                            env=graph_env(domain), stdout=log, stderr=subprocess.STDOUT)
    try:
        assert lis.spin_for(20.0, until=lambda: sum(m.linear.x != 0.0 for m in got) >= 5), \
            'fewer than 5 non-zero commands reached the stand-in'
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(timeout=10)
        lis.spin_for(1.0)
    finally:
        if proc.poll() is None:
            proc.kill()
        lis.close()
        log.close()
    assert code == 0, (tmp_path / 'excite.log').read_text()
    v = np.array([m.linear.x for m in got])
    assert np.count_nonzero(v) >= 5 and np.max(np.abs(v)) <= 0.4
    assert got[-1].linear.x == 0.0 and got[-1].angular.z == 0.0
    assert 'final zero command sent' in (tmp_path / 'excite.log').read_text()


def test_excite_node_without_a_driver_fails_saying_so(tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'diffbot_interception.nodes.excite_node',
                           '--duration', '12', '--wait-timeout', '1'], capture_output=True,
                          text=True, timeout=60, env=graph_env(quiet_domain()))
    assert proc.returncode == 1
    assert 'only 0 of 1 subscriber(s) on /cmd_vel after 1 s: is the driver running' in \
        proc.stdout + proc.stderr


def test_ctrl_c_stops_the_excitation_with_a_zero_and_keeps_the_bag(tmp_path):
    from diffbot_interception.testing.rosgraph import start_bringup, wait_for_logs, wait_for_text
    domain = quiet_domain()
    driver = start_standin(tmp_path, domain)
    out = tmp_path / 'run'
    proc = start_bringup(out, '--no-plant', '--excite', '--duration', '12', domain=domain)
    try:
        wait_for_logs(out, ['excite', 'recorder'])
        log, rec = out / 'logs' / 'excite.log', out / 'logs' / 'recorder.log'
        deadline = time.monotonic() + 30
        # the excitation under way and the driver's /odom in the bag (the recorder discovers
        # the driver's publisher by itself; on a loaded machine that took longer than 1.5 s)
        while time.monotonic() < deadline and not (
                'excitation started' in log.read_text() and 'recording /odom' in rec.read_text()):
            time.sleep(0.1)
        # into the first v steps: the excitation's own first progress line (2 s in)
        wait_for_text(log, 'progress: excitation 2 of', timeout=30)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        stop(*driver)
    assert proc.returncode == 130, stderr
    assert f'bringup: bag {out / "bag"}' in stdout and 'next: diffbot identify' in stdout
    assert (out / 'bag' / 'metadata.yaml').exists()
    cmd = [m.twist for _, m in decoded(out / 'bag', '/cmd_vel')]
    assert any(t.linear.x != 0.0 for t in cmd)
    assert cmd[-1].linear.x == 0.0 and cmd[-1].angular.z == 0.0
    assert len(cmd) < 10.0 * RATE * 0.5  # stopped early

"""``diffbot identify`` on bags written here (no ROS graph): clocks, refusals, the params file.

The bags are real MCAP files (our BagWriter) holding the odometry of test_sysid's stand-in
(its own discretisation of the true system, not the core's model), with log times a
recorder would give: commands received 1 ms after their stamp, odometry 2 ms after.
The CLI runs as a subprocess.  The graph tests (test_identify_graph.py) record the bag
through bringup against a stand-in driver process instead.
"""
import math
import subprocess
import sys

import numpy as np
import pytest
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from test_sysid import LIMITED, NOISE, PNG_MAGIC, profile, standin

from diffbot_interception.bag.writer import BagWriter
from diffbot_interception.core.params import ConfigError, load_config
from diffbot_interception.identification.bag_data import (
    HEADER,
    LOG,
    BagContentError,
    identify_record,
    read_drive_record,
)
from diffbot_interception.identification.profile import identified_params_file, read_identified, robot_scenario
from diffbot_interception.identification.sysid import identify
from diffbot_interception.testing.graph import run_diffbot
from diffbot_interception.wire.messages import fill_pose_twist, set_stamp

T0 = 1_765_000_000_000_000_000  # [ns] epoch stamps, as a robot's wall clock gives
CMD_LAG, ODOM_LAG = 1_000_000, 2_000_000  # [ns] from stamp to the recorder's receive time


def ns(t):
    return T0 + int(round(t * 1e9))


def write_bag(path, cmd, odom, kind='stamped', cmd_stamp=None, odom_stamp=None):
    """A bag of /cmd_vel (TwistStamped or Twist) and /odom; stamps default to the true times."""
    cmd_stamp = cmd_stamp or ns
    odom_stamp = odom_stamp or ns
    with BagWriter(path) as writer:
        for t, v, w in zip(*cmd):
            msg = TwistStamped() if kind == 'stamped' else Twist()
            twist = msg.twist if kind == 'stamped' else msg
            if kind == 'stamped':
                set_stamp(msg.header, cmd_stamp(t), 'base_link')
            twist.linear.x, twist.angular.z = float(v), float(w)
            writer.write_msg('/cmd_vel', msg, ns(t) + CMD_LAG)
        for i, t in enumerate(odom['t']):
            msg = Odometry()
            set_stamp(msg.header, odom_stamp(t), 'odom')
            fill_pose_twist(msg, *(odom[k][i] for k in ('x', 'y', 'theta', 'v', 'w')))
            writer.write_msg('/odom', msg, ns(t) + ODOM_LAG)
    return path


@pytest.fixture(scope='module')
def record():
    cmd = profile(20.0)
    return cmd, standin(*cmd, LIMITED, NOISE, seed=5)


@pytest.fixture(scope='module')
def stamped_bag(record, tmp_path_factory):
    return write_bag(tmp_path_factory.mktemp('identify') / 'bag', *record)


def cli(*args, cwd=None):
    return run_diffbot('identify', *args, timeout=120, cwd=cwd)


# --- reading: which clock ------------------------------------------------------------------

def test_header_stamps_when_stamped_log_time_when_not(tmp_path, record):
    cmd, odom = record
    stamped = read_drive_record(write_bag(tmp_path / 'a', cmd, odom))
    assert (stamped.cmd_clock, stamped.odom_clock, stamped.stamped) == (HEADER, HEADER, True)
    np.testing.assert_allclose(stamped.t_cmd, cmd[0] - cmd[0][0], atol=2e-9)
    np.testing.assert_allclose(stamped.t_odom, odom['t'] - cmd[0][0], atol=2e-9)
    assert stamped.clock_gap == pytest.approx((CMD_LAG - ODOM_LAG) * 1e-9, abs=1e-9)
    plain = read_drive_record(write_bag(tmp_path / 'b', cmd, odom, kind='twist'))
    assert (plain.cmd_clock, plain.odom_clock, plain.stamped) == (LOG, HEADER, False)
    # commands at their receive time: the odometry is CMD_LAG earlier relative to them
    np.testing.assert_allclose(plain.t_odom, odom['t'] - cmd[0][0] - CMD_LAG * 1e-9, atol=2e-9)
    assert plain.clock_gap == pytest.approx(-ODOM_LAG * 1e-9, abs=1e-9)
    np.testing.assert_array_equal(plain.v_cmd, cmd[1])
    np.testing.assert_allclose(plain.theta, odom['theta'], atol=1e-12)


def test_unset_header_stamps_fall_back_to_log_time(tmp_path, record):
    cmd, odom = record
    rec = read_drive_record(write_bag(tmp_path / 'bag', cmd, odom, cmd_stamp=lambda t: 0))
    assert rec.cmd_clock == LOG and rec.stamped
    assert any('header stamps are unset (0)' in n and 'log time' in n for n in rec.notes)


def test_sim_time_odometry_against_wall_time_commands_is_refused(tmp_path, record):
    cmd, odom = record
    bag = write_bag(tmp_path / 'bag', cmd, odom, kind='twist',
                    odom_stamp=lambda t: int(round(t * 1e9)))  # sim time from 0
    with pytest.raises(BagContentError, match='not on one clock'):
        read_drive_record(bag)
    proc = cli(bag, '--out', tmp_path / 'robot.yaml')
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr
    assert proc.stderr.count('\n') == 1
    assert "/cmd_vel (log time (the recorder's receive time)) and /odom (header stamps) are " \
           'not on one clock' in proc.stderr
    assert not (tmp_path / 'robot.yaml').exists()


def test_a_small_clock_offset_is_noted(tmp_path, record):
    cmd, odom = record
    rec = read_drive_record(write_bag(tmp_path / 'bag', cmd, odom,
                                   odom_stamp=lambda t: ns(t) + 200_000_000))
    assert rec.clock_gap == pytest.approx(0.199, abs=1e-6)
    assert any('+199 ms off /cmd_vel' in n and 'delay' in n for n in rec.notes)


def test_non_finite_odometry_is_dropped_and_said(tmp_path, record):
    cmd, odom = record
    bad = dict(odom, v=odom['v'].copy())
    bad['v'][[10, 20, 30]] = math.nan
    rec = read_drive_record(write_bag(tmp_path / 'bag', cmd, bad))
    assert rec.t_odom.size == odom['t'].size - 3
    assert '/odom: dropped 3 messages with non-finite values' in rec.notes


@pytest.mark.parametrize('args, words', [
    (('--cmd-topic', '/teleop/cmd_vel'), 'no /teleop/cmd_vel topic (topics: /cmd_vel, /odom)'),
    (('--odom-topic', '/cmd_vel'), '/cmd_vel is geometry_msgs/msg/TwistStamped; identify needs '
                                   'nav_msgs/msg/Odometry'),
    (('--margin', '1.5'), '--margin 1.5 is out of range; allowed (0, 1]'),
    (('--cmd-timeout', '0'), '--cmd-timeout 0 is out of range; allowed [0.001, 60] s')])
def test_bad_input_is_one_line_and_exit_2(tmp_path, stamped_bag, args, words):
    proc = cli(stamped_bag, *args, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith('diffbot identify: error: ') and words in proc.stderr
    assert proc.stderr.count('\n') == 1 and not (tmp_path / 'robot.yaml').exists()


def test_no_bag_is_one_line_and_exit_2(tmp_path):
    proc = cli(tmp_path / 'nothing', cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr == (
        f'diffbot identify: error: no bag at {tmp_path / "nothing"}\n')


# --- the params file -------------------------------------------------------------------------

def test_cli_prints_the_fit_and_writes_the_params_file(tmp_path, record, repo_root):
    cmd, odom = record
    bag = write_bag(tmp_path / 'bag', cmd, odom, kind='twist')
    proc = cli(bag, '--out', tmp_path / 'out' / 'robot.yaml', '--cmd-timeout', '0.5',
               '--margin', '0.8')
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "/cmd_vel: 1001 messages [geometry_msgs/msg/Twist], times from the log time" in out
    assert 'odometry: 100 Hz' in out and 'noise x 2' in out
    rows = {line.split()[0]: line.split() for line in out.splitlines()
            if line.startswith(('v ', 'omega '))}
    assert float(rows['v'][1]) == pytest.approx(50.0, rel=0.1)  # tau [ms]
    assert float(rows['omega'][1]) == pytest.approx(80.0, rel=0.1)
    assert float(rows['v'][-3]) > 0.9 and float(rows['omega'][-3]) > 0.9  # R^2
    figure = tmp_path / 'out' / 'robot_fit.png'
    assert figure.read_bytes().startswith(PNG_MAGIC)
    flat = read_identified(tmp_path / 'out' / 'robot.yaml')
    assert flat['plant.model'] == 'velocity_lag'
    assert flat['plant.tau_v'] == pytest.approx(0.05, rel=0.1)
    assert flat['plant.tau_w'] == pytest.approx(0.08, rel=0.1)
    assert flat['plant.v_max'] == pytest.approx(0.4, rel=0.05)
    assert flat['plant.alpha_max'] == pytest.approx(4.0, rel=0.15)
    assert math.isnan(flat['plant.w_max']) and math.isnan(flat['plant.a_max'])
    assert flat['sensing.noise_xy'] == pytest.approx(NOISE['xy'], rel=0.2)
    cfg = load_config(tmp_path / 'out' / 'robot.yaml')  # the whole file loads as it is
    assert cfg.plant.model == 'velocity_lag' and cfg.plant.tau_v == flat['plant.tau_v']
    assert cfg.sensing.noise_theta == flat['sensing.noise_theta']
    assert cfg.scenario.dt_control == 0.01 and cfg.ros.cmd_vel_stamped is False
    assert cfg.ros.cmd_vel_timeout == 0.5
    assert cfg.limits.v_max == pytest.approx(0.8 * flat['plant.v_max'])
    assert cfg.limits.alpha_max == pytest.approx(0.8 * flat['plant.alpha_max'])
    assert cfg.limits.w_max == pytest.approx(0.8 * 1.5, rel=0.02)  # not seen: the range driven
    # no --config: the robot profile's gains, a circle it can drive from where it stands
    profile = load_config(repo_root / 'config' / 'real_robot.yaml')
    assert cfg.fosmc.gains_interception == profile.fosmc.gains_interception
    sc = cfg.scenario
    assert sc.anchor == 'robot' and cfg.ros.mode == 'realtime' and sc.trajectory == 'circle'
    assert sc.v_d == pytest.approx(0.5 * cfg.limits.v_max)
    assert abs(sc.w_d) <= 0.5 * cfg.limits.w_max and sc.v_d / sc.w_d >= 0.5
    assert 'scenario: a circle of radius 0.5 m at 0.16 m/s, starting at the robot, 12 s, ' \
           'realtime (the default; --config FILE keeps your own)' in out
    assert 'the reference needs' not in out
    assert f'next: diffbot tune --config {tmp_path / "out" / "robot.yaml"} --bounds g1=0:20 ' \
           'g2=0:20 T_h=0.05:1.5 --out tuned.yaml' in out


def test_a_base_config_keeps_its_scenario_and_is_warned_when_too_fast(tmp_path, record,
                                                                      paper_yaml):
    cmd, odom = record
    bag = write_bag(tmp_path / 'bag', cmd, odom)
    proc = cli(bag, '--out', tmp_path / 'robot.yaml', '--config', paper_yaml)
    assert proc.returncode == 0, proc.stderr
    cfg = load_config(tmp_path / 'robot.yaml')
    assert cfg.scenario.v_d == 4.0 and cfg.plant.model == 'velocity_lag'
    assert 'scenario: a circle of radius 4 m at 4 m/s, fixed in the odom frame, 10 s, ' \
           'lockstep\n' in proc.stdout
    assert 'diffbot identify: warning: the reference needs 4 m/s, above limits.v_max 0.36 m/s: ' \
           'the robot cannot track it' in proc.stdout


def test_robot_scenario_is_a_circle_within_the_limits():
    slow = robot_scenario(0.4, 1.0, False)
    assert slow['scenario.v_d'] == 0.2 and slow['scenario.w_d'] == pytest.approx(0.4)  # r = 0.5
    tight = robot_scenario(2.0, 1.0, True)  # fast but slow to turn: a wider circle
    assert tight['scenario.v_d'] == 1.0 and tight['scenario.w_d'] == pytest.approx(0.5)
    assert tight['ros.cmd_vel_stamped'] is True and slow['ros.cmd_vel_stamped'] is False


def test_identified_params_file_sets_every_key_through_the_loader(tmp_path, record, paper_yaml):
    cmd, odom = record
    ident = identify(*cmd, odom['t'], odom['x'], odom['y'], odom['theta'], odom['v'], odom['w'])
    base = load_config(paper_yaml, {'strategy.name': 'reference'})
    out = identified_params_file(ident, base, tmp_path / 'r.yaml', header=['first', 'second'])
    assert out.path.read_text().startswith('# first\n# second\n/**:\n')
    assert out.cfg.strategy.name == 'reference' and out.cfg.scenario.dt_control == 0.01
    assert repr(load_config(out.path).flat()) == repr(out.cfg.flat())  # NaN as NaN
    flat = read_identified(out.path)
    for key, value in out.values.items():
        assert flat[key] == value or (math.isnan(flat[key]) and math.isnan(value)), key
    with pytest.raises(ConfigError, match="'ros.cmd_vel_timeout' = 100.0 is out of range"):
        identified_params_file(ident, base, tmp_path / 'x.yaml',
                               overrides={'ros.cmd_vel_timeout': 100.0})


def test_identify_recording_is_the_core_fit(tmp_path, record):
    cmd, odom = record
    rec = read_drive_record(write_bag(tmp_path / 'bag', cmd, odom))
    ident = identify_record(rec)
    core = identify(*cmd, odom['t'], odom['x'], odom['y'], odom['theta'], odom['v'], odom['w'])
    assert ident.v.tau == pytest.approx(core.v.tau, rel=1e-6)
    assert ident.w.delay == pytest.approx(core.w.delay, abs=1e-6)


# --- the excitation's flags ------------------------------------------------------------------

@pytest.mark.parametrize('args, words', [
    (('--excite',), "--excite drives a real robot's driver: use it with --no-plant"),
    (('--no-plant', '--excite', '--v-max', '-2'),
     '--excite: v_max = -2.0 is out of range; allowed (0, 1000]'),
    (('--no-plant', '--excite', '--duration', '5'),
     '--excite: duration = 5.0 is out of range; allowed [12, 100000] (identify needs 10 s of '
     'recorded commands)')])
def test_bringup_refuses_bad_excitation_before_any_node_starts(tmp_path, args, words):
    proc = subprocess.run([sys.executable, '-m', 'diffbot_interception.launch.bringup', '--out',
                           str(tmp_path / 'run'), *args], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2 and proc.stderr == f'bringup: error: {words}\n'
    assert not (tmp_path / 'run').exists()


@pytest.mark.parametrize('args, words', [
    (('--rate', '5'), 'rate = 5.0 is out of range; allowed [10, 1000] Hz'),
    (('--w-max', 'nan'), 'w_max = nan is out of range; allowed (0, 1000]')])
def test_excite_node_refuses_bad_flags(args, words):
    proc = subprocess.run([sys.executable, '-m', 'diffbot_interception.nodes.excite_node', *args],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr == f'excite_node: error: {words}\n'

"""Issue 22 item 4: the README's four steps, as printed, on two stand-in bases unlike our models.

standin_bases.py runs as a process (its own side-by-side dynamics, 50 Hz odometry): the
skid-steer with slip, an effective track width and a left/right asymmetry, under /husky
names; the differential robot with static gains 0.7 / 0.5 and a deadband, under our names.
Each: ``bringup --no-plant --excite`` -> the ``next:`` identify line -> a circle set here at
60 % of what the robot achieved (not identify's choice) -> the ``next:`` tune line -> deploy
with ``bringup --no-plant --config tuned.yaml`` and the remaps tune prints, beside the
profile's gains on the same file; path error from the bags (mcap_ros2), largest over the
last half.

The skid-steer's /husky names are also issue 22 item 1's driver under names of its own
(this test took over test_identify_names.py's graph run): the names reach every step (the
bag's counts, identify's topics, found by type without the flags too, robot.yaml's header,
tune's deploy line, which the deploy runs use), and the excitation began only once the
recorder recorded the driver's odometry.  The deploy runs start after ``--startup-delay 3``
(as test_identify_graph.py's; bringup's default 6 s only waits longer for the same graph).
"""
import shlex
import time

import numpy as np
import pytest

from diffbot_interception.core.params import default_config_path, dump_config, load_config
from diffbot_interception.core.paths.timed import path_error
from diffbot_interception.identification.driver_topics import read_remaps
from diffbot_interception.testing import standin_bases
from diffbot_interception.testing.robotgraph import decoded, diffbot, quiet_domain, stop
from diffbot_interception.testing.rosgraph import graph_env, run_bringup

EXCITE = {'skid': ('0.6', '1.2'), 'gain': ('0.5', '1.5')}  # --v-max, --w-max
NAMES = {'skid': ('/husky/cmd_vel', '/husky/odom'), 'gain': ('/cmd_vel', '/odom')}
SHARE, RUN = 0.6, 12.0  # the circle asks SHARE of what the robot achieved; its length [s]
STARTUP = '3'  # [s] the deploy runs' --startup-delay


def start_base(run_dir, domain, kind, *args):
    import subprocess
    import sys
    log = open(run_dir / f'{kind}.log', 'w')
    proc = subprocess.Popen([sys.executable, str(standin_bases.__file__), kind, *args],
                            env=graph_env(domain), stdout=log, stderr=subprocess.STDOUT)
    return proc, log


def remap_args(kind):
    cmd, odom = NAMES[kind]
    if cmd == '/cmd_vel':
        return []
    return ['--ros-args', '-r', f'cmd_vel:={cmd}', '-r', f'odom:={odom}']


def printed(out, prefix):
    line = next(ln for ln in out.splitlines() if prefix in ln)
    return shlex.split(line[line.index(prefix) + len(prefix):].split(';')[0])


def last_half_start(ref):
    """The stamp [s] at which the run's last half begins: RUN / 2 before the reference's end
    (a recorder that subscribed late under load leaves the bag's first seconds out, which
    would otherwise move the window of one run against the other's)."""
    assert ref[-1, 0] - ref[0, 0] >= 0.5 * RUN - 0.1, 'the bag lacks the run\'s last half'
    return ref[-1, 0] - 0.5 * RUN


def path_error_last_half(bag, odom_topic):
    def poses(topic):
        return np.array([(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                          m.pose.pose.position.x, m.pose.pose.position.y)
                         for _, m in decoded(bag, topic)])
    ref, odom = poses('/reference'), poses(odom_topic)
    half = last_half_start(ref)
    sel = (odom[:, 0] >= half) & (odom[:, 0] <= ref[-1, 0])
    assert np.count_nonzero(sel) > 100
    return path_error(ref[:, 1:], odom[sel, 1:])


def truth_error_last_half(bag, truth_file):
    """The same path error of the stand-in's true pose (its --truth file) over the run's last
    half: the robot's own error, without the odometry's 2 mm noise, which alone puts about
    6 mm under the largest of the odometry's 300 samples."""
    ref = np.array([(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                     m.pose.pose.position.x, m.pose.pose.position.y)
                    for _, m in decoded(bag, '/reference')])
    truth = np.loadtxt(truth_file, delimiter=',', ndmin=2)
    half = last_half_start(ref)
    sel = (truth[:, 0] >= half) & (truth[:, 0] <= ref[-1, 0])
    assert np.count_nonzero(sel) > 100
    return path_error(ref[:, 1:], truth[sel, 1:3])


def circle_config(robot, out):
    """robot.yaml with a circle at SHARE of what the robot achieved (limits.* are 0.9 x the
    achieved values / the gain, in command space), its header kept."""
    cfg = load_config(robot)
    v_ach = cfg.limits.v_max * cfg.limits.gain_v / 0.9
    w_ach = cfg.limits.w_max * cfg.limits.gain_w / 0.9
    v_d, w_d = SHARE * v_ach, SHARE * w_ach
    cfg = cfg.replace(**{'scenario.v_d': v_d, 'scenario.w_d': w_d, 'scenario.duration': RUN})
    dump_config(cfg, out)
    header = ''.join(ln + '\n' for ln in robot.read_text().splitlines() if ln.startswith('#'))
    out.write_text(header + out.read_text())
    return v_d, w_d, v_ach, w_ach


def profile_config(out, v_d, w_d):
    """config/real_robot.yaml, the profile a robot runs before identify and tune, on the test's
    circle (v_d, w_d) for RUN s: its gains, horizon and limits, without the identified model's
    gain compensation and steady-error term (issue 22's item 4 report ran it so)."""
    cfg = load_config(default_config_path('real_robot.yaml'))
    dump_config(cfg.replace(**{'scenario.v_d': v_d, 'scenario.w_d': w_d,
                               'scenario.duration': RUN}), out)
    return out


def check_excitation_names(kind, rec, bag):
    """The excitation under the base's names: bringup's counts name them, the driver's
    odometry was recorded before the first command and the lead-in (0.5 s) is in the bag."""
    cmd_topic, odom_topic = NAMES[kind]
    assert f'({cmd_topic} ' in rec.stdout and f'{odom_topic} ' in rec.stdout, rec.stdout
    cmd, odom = decoded(bag, cmd_topic), decoded(bag, odom_topic)
    assert odom[0][0] < cmd[0][0]  # odometry recorded before the first command
    first_move = next(t for t, m in cmd if m.twist.linear.x != 0.0 or m.twist.angular.z != 0.0)
    before = [t for t, _ in odom if t < first_move]
    assert len(before) >= 0.3 * standin_bases.ODOM_RATE  # the lead-in (0.5 s) is in the bag


def check_identify_names(kind, ident_args, ident, robot, bag, tmp_path):
    """identify as printed names the topics (flags on the printed line for names not ours),
    robot.yaml's header keeps the remaps; without the flags the topics are found by type."""
    cmd_topic, odom_topic = NAMES[kind]
    assert ident_args[:2] == ['diffbot', 'identify']
    assert ('--cmd-topic' in ident_args) == bool(remap_args(kind)), ident_args
    assert f'{cmd_topic}: ' in ident.stdout and f'{odom_topic}: ' in ident.stdout
    if not remap_args(kind):
        assert read_remaps(robot) == ''
        return
    assert f'# driver topics: --remap cmd_vel:={cmd_topic} --remap odom:={odom_topic}' in \
        robot.read_text()
    plain, _ = diffbot('identify', bag, '--out', tmp_path / 'plain.yaml')
    assert plain.returncode == 0, plain.stderr
    assert f'found by type: {cmd_topic} (commands), {odom_topic} (odometry)' in plain.stdout


def check_deploy_names(kind, deploy, tuned):
    """tune's deploy line (and tuned.yaml's header) carry the remaps, nothing else."""
    cmd_topic, odom_topic = NAMES[kind]
    remaps = f' --remap cmd_vel:={cmd_topic} --remap odom:={odom_topic}' if remap_args(kind) \
        else ''
    assert deploy == ['bringup', '--no-plant', '--config', str(tuned), *remaps.split()]
    assert read_remaps(tuned) == remaps


@pytest.mark.parametrize('kind', ['skid', 'gain'])
def test_the_readme_steps_on_a_base_unlike_our_models(tmp_path, kind):
    domain = quiet_domain()
    remaps = [a for pair in zip(['--remap'] * 2, [f'cmd_vel:={NAMES[kind][0]}',
                                                  f'odom:={NAMES[kind][1]}']) for a in pair] \
        if remap_args(kind) else []
    truth_file = tmp_path / 'truth.csv'
    base = start_base(tmp_path, domain, kind, '--seed', '1', '--truth', str(truth_file),
                      *remap_args(kind))
    try:
        v_max, w_max = EXCITE[kind]
        rec = run_bringup(tmp_path / 'excite', '--no-plant', '--excite', '--duration', '20',
                          '--v-max', v_max, '--w-max', w_max, *remaps, domain=domain,
                          timeout=150)
        assert rec.returncode == 0, rec.stdout + rec.stderr
        bag = tmp_path / 'excite' / 'bag'
        check_excitation_names(kind, rec, bag)
        ident_args = printed(rec.stdout, 'bringup: next: ')
        robot = tmp_path / 'robot.yaml'
        ident_args[ident_args.index('--out') + 1] = str(robot)
        start = time.perf_counter()
        ident, _ = diffbot(*ident_args[1:])
        ident_wall = time.perf_counter() - start
        assert ident.returncode == 0, ident.stdout + ident.stderr
        check_identify_names(kind, ident_args, ident, robot, bag, tmp_path)
        rows = {ln.split()[0]: ln.split() for ln in ident.stdout.splitlines()
                if ln.startswith(('v ', 'omega '))}
        assert float(rows['v'][-4]) >= 0.9 and float(rows['omega'][-4]) >= 0.9  # held-out
        circle = tmp_path / 'circle.yaml'
        v_d, w_d, v_ach, w_ach = circle_config(robot, circle)
        tune_args = printed(ident.stdout, 'next: ')
        tune_args[tune_args.index('--config') + 1] = str(circle)
        tuned = tmp_path / 'tuned.yaml'
        tune_args[tune_args.index('--out') + 1] = str(tuned)
        tune, tune_wall = diffbot(*tune_args[1:])
        wall = ident_wall + tune_wall  # the plain identify of check_identify_names left out
        print(f'\n{kind}: achieved v {v_ach:.3g} m/s, omega {w_ach:.3g} rad/s; circle '
              f'{v_d:.3g} m/s, radius {v_d / w_d:.3g} m; identify + tune {wall:.1f} s wall')
        print(ident.stdout + tune.stdout)
        assert tune.returncode == 0, tune.stdout + tune.stderr
        deploy = printed(tune.stdout, 'on the robot: ')
        check_deploy_names(kind, deploy, tuned)
        profile = profile_config(tmp_path / 'profile.yaml', v_d, w_d)
        errors, truth = {}, {}
        for name, config in (('tuned', tuned), ('profile', profile)):
            args = list(deploy[1:])
            args[args.index('--config') + 1] = str(config)
            run = run_bringup(tmp_path / name, *args, '--no-figures', '--startup-delay',
                              STARTUP, domain=domain, timeout=120)
            assert run.returncode == 0, run.stdout + run.stderr
            print(''.join(ln + '\n' for ln in (run.stdout + run.stderr).splitlines() if 'warning' in ln))
            errors[name] = path_error_last_half(tmp_path / name / 'bag', NAMES[kind][1])
            truth[name] = truth_error_last_half(tmp_path / name / 'bag', truth_file)
    finally:
        stop(*base)
    for label, errs in (('odometry', errors), ('true pose', truth)):
        print(f'{kind}: path error over the last half [m], {label}: ' + '; '.join(
            f'{n} max {e.max():.4f} mean {e.mean():.4f}' for n, e in errs.items()))
    assert errors['tuned'].max() < 0.025
    assert wall < 60.0
    # better than the profile's gains on the same circle (the profile as shipped, what the
    # robot ran before identify and tune): the robot's own path (its true pose), as the
    # odometry's noise floor (about 6 mm) would hide a tuned error of about 1 mm
    assert truth['tuned'].max() < truth['profile'].max(), truth

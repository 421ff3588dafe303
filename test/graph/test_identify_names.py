"""Issue 22 item 1: a driver under names of its own (/husky/cmd_vel, /husky/odom).

The unit part picks topics by type from a bag's topic list (tools.driver_topics). The graph
part starts the stand-in driver (standin.py) remapped under /husky, runs the README's steps
as bringup and identify print them (``next:`` lines taken from their output, run as they
are), and checks that the names reach every step: the bag's counts, identify's topics (found
by type, no flags needed), robot.yaml's header, tune's deploy line; and that the
excitation began only once the recorder recorded the driver's odometry.
"""
import shlex
from types import SimpleNamespace

import pytest

from diffbot_interception.identification.driver_topics import (
    TopicChoiceError,
    find_topics,
    read_remaps,
    remap_comment,
    remap_flags,
)
from diffbot_interception.testing import standin
from diffbot_interception.testing.robotgraph import decoded, diffbot, quiet_domain, start_standin, stop
from diffbot_interception.testing.rosgraph import run_bringup

TWIST, STAMPED = 'geometry_msgs/msg/Twist', 'geometry_msgs/msg/TwistStamped'
ODOM = 'nav_msgs/msg/Odometry'
REMAPS = ('--remap', 'cmd_vel:=/husky/cmd_vel', '--remap', 'odom:=/husky/odom')


def info(**topics):
    """A bag's {topic: TopicInfo-like} of name=(type, count) (names with '__' for '/')."""
    return {name.replace('__', '/'): SimpleNamespace(type=t, message_count=n)
            for name, (t, n) in topics.items()}


def test_one_topic_of_each_type_is_taken_whatever_its_name():
    bag = info(__husky__cmd_vel=(STAMPED, 10), __husky__odom=(ODOM, 20), __tf=('tf2_msgs/msg/TFMessage', 5))
    assert find_topics(bag) == ('/husky/cmd_vel', '/husky/odom')


def test_of_several_the_ones_named_cmd_vel_and_odom():
    """Our own bags hold /reference (Odometry) and /perturbation (Twist) beside them."""
    bag = info(__cmd_vel=(STAMPED, 10), __perturbation=(TWIST, 10), __odom=(ODOM, 20),
               __reference=(ODOM, 20), __empty__odom2=(ODOM, 0))
    assert find_topics(bag) == ('/cmd_vel', '/odom')
    assert find_topics(bag, '/perturbation') == ('/perturbation', '/odom')


def test_ambiguous_or_missing_topics_ask_for_the_flag_listing_candidates():
    bag = info(__a__cmd_vel=(STAMPED, 10), __b__cmd_vel=(STAMPED, 12), __odom=(ODOM, 20))
    with pytest.raises(TopicChoiceError) as exc:
        find_topics(bag)
    text = str(exc.value)
    assert '/a/cmd_vel [geometry_msgs/msg/TwistStamped, 10 messages]' in text
    assert '/b/cmd_vel' in text and '--cmd-topic NAME' in text
    with pytest.raises(TopicChoiceError, match='no odometry topic .* topics: /a/cmd_vel'):
        find_topics(info(__a__cmd_vel=(STAMPED, 10)))


def test_remap_flags_round_trip_through_a_header(tmp_path):
    assert remap_flags('/cmd_vel', '/odom') == ''
    flags = remap_flags('/husky/cmd_vel', '/odom')
    assert flags == ' --remap cmd_vel:=/husky/cmd_vel'
    path = tmp_path / 'p.yaml'
    path.write_text(f'# first\n# {remap_comment("/husky/cmd_vel", "/husky/odom")}\n/**:\n')
    assert read_remaps(path) == ' --remap cmd_vel:=/husky/cmd_vel --remap odom:=/husky/odom'
    path.write_text(f'# {remap_comment("/cmd_vel", "/odom")}\n/**:\n')
    assert read_remaps(path) == '' and read_remaps(None) == ''


def _next(out, prefix):
    """The arguments of the printed line ``next: <prefix> ...`` (as the user copies it)."""
    line = next(ln for ln in out.splitlines() if f'next: {prefix}' in ln)
    return shlex.split(line[line.index('next: ') + len('next: '):])


def test_remapped_driver_the_printed_steps_run_as_printed(tmp_path):
    domain = quiet_domain()
    driver = start_standin(tmp_path, domain, '--seed', '6', '--ros-args', '-r',
                           'cmd_vel:=/husky/cmd_vel', '-r', 'odom:=/husky/odom')
    try:
        proc = run_bringup(tmp_path / 'run', '--no-plant', '--excite', '--duration', '14',
                           '--v-max', '0.4', '--w-max', '1.2', *REMAPS, domain=domain,
                           timeout=120)
    finally:
        stop(*driver)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    bag = tmp_path / 'run' / 'bag'
    assert '(/husky/cmd_vel ' in proc.stdout and '/husky/odom ' in proc.stdout
    cmd, odom = decoded(bag, '/husky/cmd_vel'), decoded(bag, '/husky/odom')
    assert odom[0][0] < cmd[0][0]  # odometry recorded before the first command
    first_move = next(t for t, m in cmd if m.twist.linear.x != 0.0 or m.twist.angular.z != 0.0)
    before = [t for t, _ in odom if t < first_move]
    assert len(before) >= 0.3 * standin.ODOM_RATE  # the lead-in (0.5 s) is in the bag

    args = _next(proc.stdout, 'diffbot identify')
    assert args[:2] == ['diffbot', 'identify'] and '--cmd-topic' in args
    robot = tmp_path / 'robot.yaml'
    args[args.index('--out') + 1] = str(robot)
    ident, _ = diffbot(*args[1:], '--cmd-timeout', standin.TIMEOUT)
    assert ident.returncode == 0, ident.stderr
    assert '/husky/cmd_vel: ' in ident.stdout and '/husky/odom: ' in ident.stdout
    assert '# driver topics: --remap cmd_vel:=/husky/cmd_vel --remap odom:=/husky/odom' in \
        robot.read_text()
    # found by type without the flags too (the bag holds one of each type besides ours)
    plain, _ = diffbot('identify', bag, '--out', tmp_path / 'plain.yaml')
    assert plain.returncode == 0, plain.stderr
    assert 'found by type: /husky/cmd_vel (commands), /husky/odom (odometry)' in plain.stdout

    tune_args = _next(ident.stdout, 'diffbot tune')
    tuned = tmp_path / 'tuned.yaml'
    tune_args[tune_args.index('--out') + 1] = str(tuned)
    tune, _ = diffbot(*tune_args[1:], '--max-iterations', '5')
    assert tune.returncode == 0, tune.stderr
    deploy = (f'on the robot: bringup --no-plant --config {tuned} --remap '
              'cmd_vel:=/husky/cmd_vel --remap odom:=/husky/odom;')
    assert deploy in tune.stdout
    assert read_remaps(tuned) == ' --remap cmd_vel:=/husky/cmd_vel --remap odom:=/husky/odom'

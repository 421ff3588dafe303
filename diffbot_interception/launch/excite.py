"""bringup's excitation mode: ``bringup --no-plant --excite`` records the bag identify needs.

Only the recorder and :mod:`.nodes.excite_node` start: the excitation drives the robot's
own driver (steps and chirps within ``--v-max`` and ``--w-max`` for ``--duration``) and
the recorder keeps /cmd_vel and /odom.  When the excitation ends, bringup says where the
bag is and the command that fits it (``diffbot identify``).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from diffbot_interception.core.params import ConfigError
from diffbot_interception.identification.excitation import recorded_profile
from diffbot_interception.launch.supervisor import NodeProcess

DURATION = 60.0  # [s] excitation length when --duration is not given
RATE = 50.0  # [Hz] command rate (the excite node's default)
WAIT_TIMEOUT = 30.0  # [s] for the driver (and the recorder) to subscribe to cmd_vel
MODULE = 'diffbot_interception.nodes.excite_node'


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of the excitation mode."""
    p.add_argument('--excite', action='store_true',
                   help='with --no-plant: drive the robot through the identification '
                        'excitation (steps and chirps in v and omega) and record it for '
                        '`diffbot identify`; --duration is its length (default: 60 s)')
    p.add_argument('--v-max', type=float, default=0.3,
                   help='--excite: largest |v| commanded [m/s] (default: %(default)s)')
    p.add_argument('--w-max', type=float, default=1.0,
                   help='--excite: largest |omega| commanded [rad/s] (default: %(default)s)')


def duration(args) -> float:
    """The excitation's length [s]: --duration, else DURATION."""
    return DURATION if args.duration is None else float(args.duration)


def node_args(args) -> list[str]:
    """The excite node's own flags (after the ROS arguments' end, ``--``)."""
    return ['--', '--duration', repr(duration(args)), '--v-max', repr(float(args.v_max)),
            '--w-max', repr(float(args.w_max)), '--rate', repr(RATE), '--wait-subscribers',
            '1' if args.no_record else '2', '--wait-odom', '0' if args.no_record else '1',
            '--wait-timeout', repr(WAIT_TIMEOUT)]


def check(args) -> None:
    """Refuse bad excitation flags before any node starts (ConfigError names the flag)."""
    if not args.no_plant:
        raise ConfigError('--excite drives a real robot\'s driver: use it with --no-plant')
    try:
        recorded_profile(duration(args), args.v_max, args.w_max, 1.0 / RATE)
    except ValueError as exc:
        raise ConfigError(f'--excite: {str(exc).removeprefix("excitation_profile: ")}') from None


def processes(args, run_dir: Path, params: Path, ros_args=()) -> list[NodeProcess]:
    """The recorder (unless --no-record) and the excite node, with bringup's namespace and
    remaps (``ros_args``) so the excitation reaches a driver under its own topic names."""
    procs = []
    if not args.no_record:
        procs.append(NodeProcess('recorder', 'diffbot_interception.nodes.recorder_node',
                                 [*ros_args, '-p', f'bag_path:={run_dir / "bag"}'], params,
                                 run_dir, False))
    procs.append(NodeProcess('excite', MODULE, [*ros_args, *node_args(args)], params, run_dir,
                             False))
    return procs


def wall_limit(args) -> float:
    """[s] after which bringup stops the run whatever the excite node does."""
    return WAIT_TIMEOUT + duration(args) + 30.0


def finish(run_dir: Path, args, topics=None) -> int:
    """Say where the bag is and what to run next; 1 if it lacks the driver's command or
    odometry topic.  ``topics``: ``{name as the nodes give it: resolved name}`` (bringup's
    namespace and remaps); the bag holds the resolved names, and the printed ``next:``
    line names them when they are not /cmd_vel and /odom."""
    print(f'bringup: excitation: {duration(args):g} s of steps and chirps, |v| <= '
          f'{args.v_max:g} m/s, |omega| <= {args.w_max:g} rad/s')
    if args.no_record:
        print(f'bringup: done (no recording); run directory {run_dir}')
        return 0
    from diffbot_interception.bag.reader import BagError, topic_counts
    from diffbot_interception.identification.driver_topics import DEFAULTS
    names = {ours: (topics or {}).get(ours, full) for ours, full in DEFAULTS.items()}
    bag = run_dir / 'bag'
    try:
        counts = topic_counts(bag)
    except BagError as exc:
        print(f'bringup: no bag was recorded: {exc}', file=sys.stderr)
        return 1
    cmd_topic, odom_topic = names['cmd_vel'], names['odom']
    cmd, odom = counts.get(cmd_topic, 0), counts.get(odom_topic, 0)
    print(f'bringup: bag {bag} ({cmd_topic} {cmd} messages, {odom_topic} {odom} messages)')
    if cmd == 0 or odom == 0:
        print(f'bringup: the bag lacks {cmd_topic if cmd == 0 else odom_topic}: is the driver '
              'running in this ROS domain, on these topics?', file=sys.stderr)
        return 1
    print(f'bringup: next: diffbot identify {bag} --out robot.yaml{identify_flags(names)}')
    return 0


def identify_flags(names) -> str:
    """``--cmd-topic``/``--odom-topic`` for identify when the driver's names are not ours (the
    recorder keeps every topic it discovers, so the bag may hold others of the same types)."""
    return ''.join(f' {flag} {names[ours]}' for ours, flag in
                   (('cmd_vel', '--cmd-topic'), ('odom', '--odom-topic'))
                   if names[ours] != f'/{ours}')

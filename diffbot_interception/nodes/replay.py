"""``mcap_replay``: play a rosbag2 MCAP bag back onto its topics, as ``ros2 bag play``.

It plays a bag directory (ours, rosbag2's, or another tool's such as ``rosbags``) or a
bare ``.mcap`` file at the recorded timing, as the stored CDR bytes (no
deserialization), on publishers with the recorded reliability and durability (or the
``--qos-profile-overrides-path`` profile).  As rosbag2 Jazzy's player: bag time starts at
the bag's first message plus ``--start-offset`` and runs at ``--rate``; a message goes
out when bag time reaches its log time; the filters are ``--topics``, ``--regex``,
``--exclude-topics`` (alias ``--exclude``) and ``--exclude-regex``; ``--clock [HZ]``
publishes ``/clock`` and skips a recorded one.  The node's std_srvs/Trigger services
``~/pause``, ``~/resume``, ``~/toggle_paused``, ``~/is_paused`` (success = paused),
``~/play_next`` (success = a message was published; only while paused) and ``~/stop``
mirror rosbag2's.  A file cut short plays up to where it is readable, with one warning.
The logic without ROS lives in ``bag.playback``, ``bag.player``, ``bag.survey`` and
``bag.qos_overrides``.
"""
import argparse
import math
import signal
import sys
import threading
import time

import rclpy
from mcap.exceptions import McapError
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.executors import MultiThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from diffbot_interception.bag import playback
from diffbot_interception.bag.msgdefs import DefinitionNotFoundError, message_class
from diffbot_interception.bag.player import Player
from diffbot_interception.bag.qos import qos_from_yaml
from diffbot_interception.bag.qos_overrides import load_overrides, to_profile
from diffbot_interception.bag.reader import BagError, iter_raw, topic_info
from diffbot_interception.bag.survey import describe_cut, survey
from diffbot_interception.nodes.process import apply_discovery_defaults

PROG = 'mcap_replay'
parse_remaps, split_ros_args = playback.parse_remaps, playback.split_ros_args
EXAMPLES = '''examples:
  mcap_replay runs/latest/bag --rate 2 --topics /odom /reference
  mcap_replay bag_0.mcap --remap /odom:=/odom_replayed --clock --loop
  mcap_replay runs/latest/bag --start-offset 5 --exclude-regex '/diag.*' --namespace /robot1
  mcap_replay runs/latest/bag --start-paused --qos-profile-overrides-path qos.yaml'''


def _non_negative(text):
    value = float(text)
    if not 0 <= value < math.inf:
        raise argparse.ArgumentTypeError(f'{text} is not a finite number >= 0')
    return value


def _positive(text):
    value = float(text)
    if not 0 < value < math.inf:
        raise argparse.ArgumentTypeError(f'{text} is not a finite number > 0')
    return value


def build_parser():
    """Return the command-line parser of ``mcap_replay``."""
    parser = argparse.ArgumentParser(
        prog=PROG, formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EXAMPLES,
        description='Play a rosbag2 MCAP bag (directory or .mcap file) back onto its\n'
                    'topics at the recorded timing, as `ros2 bag play` does.')
    add = parser.add_argument
    add('bag', metavar='BAG', help='bag directory or .mcap file')
    add('-r', '--rate', type=_positive, default=1.0,
        help='playback speed factor (default 1.0 = recorded timing)')
    add('-l', '--loop', action='store_true', help='play again until interrupted')
    add('--topics', nargs='+', metavar='T', help='play only these topics')
    add('-e', '--regex', default='', metavar='RE',
        help='play only topics the regular expression matches whole (with --topics: either)')
    add('--exclude-topics', '--exclude', nargs='+', default=[], metavar='T',
        help='do not play these topics')
    add('-x', '--exclude-regex', default='', metavar='RE',
        help='do not play the topics the regular expression matches whole')
    add('-m', '--remap', nargs='+', action='extend', default=[], metavar='A:=B',
        help='publish recorded topic A on topic B')
    add('--namespace', default='', metavar='NS',
        help='play every topic under NS (after --remap; /clock stays global) and put the '
             "player's services there: NS/mcap_replay/pause ...")
    add('--start-offset', type=_non_negative, default=0.0, metavar='S',
        help="start S seconds after the bag's first message [s]")
    add('-p', '--start-paused', action='store_true',
        help='start paused (~/resume, ~/toggle_paused or ~/play_next to go on)')
    add('--qos-profile-overrides-path', metavar='FILE',
        help="YAML of QoS profiles per recorded topic, rosbag2's format")
    add('--clock', type=_positive, nargs='?', const=True, default=False, metavar='HZ',
        help='publish /clock from the bag time at HZ (default --clock-rate); a recorded '
             '/clock is skipped')
    add('--clock-rate', type=_positive, default=None, metavar='HZ',
        help='/clock rate of a bare --clock [Hz] (default 100)')
    add('--start-delay', type=_non_negative, default=0.0, metavar='S',
        help='wait S seconds after creating the publishers [s]')
    add('--wait-for-subscribers', type=_non_negative, default=0.0, metavar='S',
        help='wait up to S seconds until every topic has a subscriber [s]')
    return parser


def _plan(args):
    """Check everything before ROS starts; return the plan (a dict); raises on bad input."""
    clock_hz = playback.clock_hz(args.clock, args.clock_rate)
    remaps, ns = playback.parse_remaps(args.remap), playback.check_namespace(args.namespace)
    overrides = {} if args.qos_profile_overrides_path is None else \
        load_overrides(args.qos_profile_overrides_path)
    bag = survey(args.bag)
    info = {t: i for t, i in topic_info(args.bag).items() if i.message_count > 0}
    missing = sorted({playback.absolute(t) for t in args.topics or []} - set(info))
    if not info or missing:
        raise BagError(f'{args.bag}: no messages ' + (f'on {", ".join(missing)}' if missing
                                                      else 'to play'))
    chosen = playback.select_topics(
        info, args.topics or [], args.regex, args.exclude_topics + ['/clock'] * bool(clock_hz),
        args.exclude_regex)
    if not chosen:
        raise BagError(f'{args.bag}: no messages to play (the filters leave no topic)')
    start = bag.start_ns + int(round(args.start_offset * 1e9))
    if start > bag.end_ns:
        raise ValueError(f'--start-offset {args.start_offset:g} s is past the bag\'s last '
                         f'message ({(bag.end_ns - bag.start_ns) * 1e-9:.3f} s)')
    warnings = [describe_cut(cut, bag.start_ns) for cut in bag.cuts]
    warnings += [f'--qos-profile-overrides-path: {t} is not a topic of the bag (ignored)'
                 for t in overrides if t not in info]
    for topic, topic_info_ in list(chosen.items()):
        try:
            message_class(topic_info_.type)
        except (DefinitionNotFoundError, ValueError) as exc:  # as rosbag2: skip, say so
            warnings.append(f'not playing {topic}: {exc} (type not installed)')
            del chosen[topic]
    if not chosen:
        raise BagError(f'{args.bag}: no topic of an installed message type to play')
    qos = {t: to_profile(overrides[t]) if t in overrides else
           qos_from_yaml(i.offered_qos_profiles) for t, i in chosen.items()}
    return dict(topics=chosen, qos=qos, start_ns=start, bag_start_ns=bag.start_ns,
                clock_hz=clock_hz, namespace=ns,
                names={t: playback.output_name(t, remaps, ns) for t in chosen},
                warnings=warnings)


def _trigger(action):
    """A Trigger callback: ``action()`` returns ``(success, message)``."""
    def callback(_request, response):
        response.success, response.message = action()
        return response
    return callback


def _create_services(node, player, bag_start_ns):
    """The rosbag2-like control services, std_srvs/Trigger, under the node's name."""
    def _paused_text(player):
        if not player.is_paused():
            return 'playing'
        return f'paused at {(player.clock.bag_now() - bag_start_ns) * 1e-9:.3f} s into the bag'

    def pause():
        player.pause()
        return True, _paused_text(player)

    def resume():
        player.resume()
        return True, _paused_text(player)

    def toggle():
        player.toggle_paused()
        return True, _paused_text(player)

    def play_next():
        done = player.play_next()
        return done, 'published the next message' if done else \
            'nothing published (only while paused, and not after the last message)'

    def stop():
        player.stop()
        return True, 'stopping'

    group = ReentrantCallbackGroup()
    actions = {'pause': pause, 'resume': resume, 'toggle_paused': toggle,
               'is_paused': lambda: (player.is_paused(), _paused_text(player)),
               'play_next': play_next, 'stop': stop}
    return [node.create_service(Trigger, f'~/{name}', _trigger(action), callback_group=group)
            for name, action in actions.items()]


def _wait_for_subscribers(publishers, timeout, player):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not player.stopped and any(
            p.get_subscription_count() == 0 for p in publishers.values()):
        time.sleep(0.02)


def _publishers(node, plan):
    """Return ``({recorded topic: publisher}, /clock publisher or None)``."""
    pubs = {t: node.create_publisher(message_class(i.type), plan['names'][t], plan['qos'][t])
            for t, i in plan['topics'].items()}
    clock = node.create_publisher(Clock, '/clock', 10) if plan['clock_hz'] else None
    return pubs, clock


def _play(args, plan, player, pubs):
    """Play the passes; return the counts per recorded topic."""
    _wait_for_subscribers(pubs, args.wait_for_subscribers, player)
    end = time.monotonic() + args.start_delay
    while not player.stopped and time.monotonic() < end:
        time.sleep(min(0.05, max(0.0, end - time.monotonic())))
    started = time.monotonic()
    while not player.stopped:
        messages = iter_raw(args.bag, topics=list(plan['topics']), start_ns=plan['start_ns'])
        if not player.play(messages, plan['start_ns']) or not args.loop:
            break
    player.finish()
    for pub in pubs.values():
        pub.wait_for_all_acked(Duration(seconds=5))
    return time.monotonic() - started


def _run(args, plan, stop):
    node = rclpy.create_node(PROG, namespace=plan['namespace'] or '/')
    executor = MultiThreadedExecutor(num_threads=2)
    counts = {t: 0 for t in plan['topics']}
    spinning = threading.Event()
    spinner = threading.Thread(target=_spin, args=(executor, spinning), daemon=True)
    try:
        pubs, clock = _publishers(node, plan)

        def publish(raw):
            pubs[raw.topic].publish(raw.data)
            counts[raw.topic] += 1

        def publish_clock(bag_ns):
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(bag_ns, 1_000_000_000)
            clock.publish(msg)

        player = Player(publish, args.rate, args.start_paused,
                        publish_clock if clock else None, 1.0 / (plan['clock_hz'] or 1.0))
        stop.player = player
        if stop.requested:
            player.stop()
        _create_services(node, player, plan['bag_start_ns'])
        executor.add_node(node)
        spinning.set()
        spinner.start()
        elapsed = _play(args, plan, player, pubs)
        text = ', '.join(f'{t}: {n}' for t, n in counts.items())
        print(f'{PROG}: published {sum(counts.values())} messages in {elapsed:.2f} s ({text})',
              flush=True)
    finally:
        spinning.clear()
        if spinner.is_alive():
            spinner.join(timeout=5)
        executor.shutdown(timeout_sec=2)
        node.destroy_node()


def _spin(executor, spinning):
    """Serve the control services until ``spinning`` is cleared."""
    while spinning.is_set():
        executor.spin_once(timeout_sec=0.05)


class _Stop:
    """SIGINT / SIGTERM: stop the player (or, before it exists, make it stop at once)."""

    def __init__(self):
        self.player, self.requested = None, False

    def __call__(self, *_):
        self.requested = True
        if self.player is not None:
            self.player.stop()


def main(argv=None):
    """Entry point of ``mcap_replay``; returns the exit code (2 on bad input)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    own, ros_args = split_ros_args(argv)
    args = build_parser().parse_args(own)
    try:
        plan = _plan(args)
    except (BagError, ValueError, OSError, McapError, DefinitionNotFoundError) as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    for warning in plan['warnings']:
        print(f'{PROG}: warning: {warning}', file=sys.stderr, flush=True)
    stop = _Stop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, stop)
    apply_discovery_defaults()
    rclpy.init(args=[PROG] + ros_args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        _run(args, plan, stop)
    except (BagError, McapError, OSError) as exc:
        print(f'{PROG}: error: {args.bag}: {exc}', file=sys.stderr)
        return 2
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""``mcap_replay``: play a rosbag2 MCAP bag back onto its topics.

It plays a bag directory (ours or one recorded by rosbag2) or a bare ``.mcap`` file at
the recorded timing: message ``k`` goes out ``(log_time_k - log_time_0) / rate``
after the first, as the stored CDR bytes (no deserialization), on publishers with the
recorded reliability and durability (latched topics stay latched). ``--clock``
publishes ``/clock`` (rosgraph_msgs/Clock) from the log times at ``--clock-rate`` and
then skips a recorded ``/clock``, so nodes with ``use_sim_time`` follow the replay.

Examples
--------
``mcap_replay runs/latest/bag --rate 2 --topics /odom /reference``
``mcap_replay bag_0.mcap --remap /odom:=/odom_replayed --clock --loop``
"""
import argparse
import signal
import sys
import threading
import time

import rclpy
from mcap.exceptions import McapError
from rclpy.duration import Duration
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from diffbot_interception.bag.msgdefs import DefinitionNotFoundError, message_class
from diffbot_interception.bag.qos import qos_from_yaml
from diffbot_interception.bag.reader import BagError, iter_raw, topic_info
from diffbot_interception.nodes.process import apply_discovery_defaults

PROG = 'mcap_replay'


def build_parser():
    """Return the command-line parser of ``mcap_replay``."""
    parser = argparse.ArgumentParser(
        prog=PROG, formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Play a rosbag2 MCAP bag (directory or .mcap file) back onto its\n'
                    'topics at the recorded timing.',
        epilog='examples:\n  mcap_replay runs/latest/bag --rate 2 --topics /odom /reference\n'
               '  mcap_replay bag_0.mcap --remap /odom:=/odom_replayed --clock --loop')
    parser.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='playback speed factor (default 1.0 = recorded timing)')
    parser.add_argument('--loop', action='store_true', help='play again until interrupted')
    parser.add_argument('--topics', nargs='+', metavar='T', help='play only these topics')
    parser.add_argument('--remap', nargs='+', action='extend', default=[], metavar='A:=B',
                        help='publish recorded topic A on topic B')
    parser.add_argument('--clock', action='store_true',
                        help='publish /clock from the log times (a recorded /clock is skipped)')
    parser.add_argument('--clock-rate', type=float, default=100.0,
                        help='/clock publishing rate with --clock [Hz] (default 100)')
    parser.add_argument('--start-delay', type=float, default=0.0, metavar='S',
                        help='wait S seconds after creating the publishers [s]')
    parser.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                        help='wait up to S seconds until every topic has a subscriber [s]')
    return parser


def split_ros_args(argv):
    """Split into ``(own arguments, ROS arguments)`` (``--ros-args`` up to ``--``).

    ``rclpy.utilities.remove_ros_args`` is not used: it also takes ``A:=B`` outside
    ``--ros-args`` (the deprecated remap syntax), which is ``--remap``'s own syntax here.
    """
    if '--ros-args' not in argv:
        return list(argv), []
    start = argv.index('--ros-args')
    rest = argv[start:]
    if '--' in rest:
        end = rest.index('--')
        return argv[:start] + rest[end + 1:], rest[:end + 1]
    return argv[:start], rest


def parse_remaps(items):
    """Return ``{'a': 'b'}`` of ``['a:=b', ...]``; ``ValueError`` if malformed."""
    remaps = {}
    for item in items:
        src, sep, dst = item.partition(':=')
        if not sep or not src or not dst:
            raise ValueError(f'--remap expects A:=B, not {item!r}')
        remaps[src] = dst
    return remaps


class Player:
    """Publish raw messages at their log-time spacing; optionally drive ``/clock``.

    Parameters
    ----------
    publishers : dict
        ``{recorded topic: rclpy publisher}``.
    rate : float
        Speed factor (> 0).
    clock_publisher : rclpy publisher or None
        ``/clock`` publisher, or ``None`` for no clock.
    clock_rate : float
        ``/clock`` messages per wall second [Hz].
    stop : threading.Event
        Set to stop playing.
    """

    def __init__(self, publishers, rate, clock_publisher, clock_rate, stop):
        self.publishers, self.rate, self.stop = publishers, rate, stop
        self.clock, self.clock_period = clock_publisher, 1.0 / clock_rate
        self.counts = {topic: 0 for topic in publishers}

    def play(self, messages):
        """Play one pass of ``messages`` (``RawMessage`` in log-time order)."""
        start = first = None
        for raw in messages:
            if start is None:
                start, first, self._next_tick = time.monotonic(), raw.log_time_ns, 0.0
            if not self._wait(start, first, (raw.log_time_ns - first) * 1e-9 / self.rate):
                return
            self.publishers[raw.topic].publish(raw.data)
            self.counts[raw.topic] += 1

    def _wait(self, start, first, offset):
        """Sleep until ``start + offset`` [s], ticking the clock; False if stopped."""
        while not self.stop.is_set():
            now = time.monotonic() - start
            if self.clock is not None:
                while self._next_tick <= now:
                    self._publish_clock(first + int(self._next_tick * self.rate * 1e9))
                    self._next_tick += self.clock_period
                wake = min(offset, self._next_tick)
            else:
                wake = offset
            if offset <= now:
                return True
            self.stop.wait(wake - now)
        return False

    def _publish_clock(self, stamp_ns):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(stamp_ns, 1_000_000_000)
        self.clock.publish(msg)


def _plan(args):
    """Return ``{topic: TopicInfo}`` to play, after the filters; raises BagError."""
    if args.rate <= 0 or args.clock_rate <= 0:
        raise BagError('--rate and --clock-rate must be > 0')
    info = {t: i for t, i in topic_info(args.bag).items() if i.message_count > 0}
    if args.topics:
        missing = sorted(set(args.topics) - set(info))
        if missing:
            raise BagError(f'{args.bag}: no messages on {", ".join(missing)}')
        info = {t: info[t] for t in args.topics}
    if args.clock:
        info.pop('/clock', None)
    if not info:
        raise BagError(f'{args.bag}: no messages to play')
    return info


def _wait_for_subscribers(publishers, timeout, stop):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not stop.is_set() and any(
            p.get_subscription_count() == 0 for p in publishers.values()):
        stop.wait(0.02)


def _run(args, plan, remaps, stop):
    node = rclpy.create_node('mcap_replay')
    try:
        pubs = {t: node.create_publisher(message_class(i.type), remaps.get(t, t),
                                         qos_from_yaml(i.offered_qos_profiles))
                for t, i in plan.items()}
        clock = node.create_publisher(Clock, '/clock', 10) if args.clock else None
        _wait_for_subscribers(pubs, args.wait_for_subscribers, stop)
        stop.wait(args.start_delay)
        player = Player(pubs, args.rate, clock, args.clock_rate, stop)
        started = time.monotonic()
        while not stop.is_set():
            player.play(iter_raw(args.bag, topics=list(plan)))
            if not args.loop:
                break
        for pub in pubs.values():
            pub.wait_for_all_acked(Duration(seconds=5))
        counts = ', '.join(f'{t}: {n}' for t, n in player.counts.items())
        print(f'{PROG}: published {sum(player.counts.values())} messages in '
              f'{time.monotonic() - started:.2f} s ({counts})', flush=True)
    finally:
        node.destroy_node()


def main(argv=None):
    """Entry point of ``mcap_replay``; returns the exit code (2 on bad input)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    own, ros_args = split_ros_args(argv)
    args = parser.parse_args(own)
    try:
        remaps = parse_remaps(args.remap)
        plan = _plan(args)
        for topic_info_ in plan.values():
            message_class(topic_info_.type)
    except (BagError, ValueError, OSError, McapError, DefinitionNotFoundError) as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    apply_discovery_defaults()
    rclpy.init(args=[PROG] + ros_args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        _run(args, plan, remaps, stop)
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())

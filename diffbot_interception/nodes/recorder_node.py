"""Recorder node: every topic of the graph into a rosbag2 MCAP bag (:mod:`..bag`).

Subscribes with ``raw=True`` (CDR bytes, never deserialized) to the topics named in
``topics`` or, when that is empty, to every topic discovered every
``discovery_period`` (except ``exclude_topics``), with a QoS that matches the
publishers' offers (transient local for latched topics) and a deep queue. Log time is
the DDS receive time (system clock, never sim time), publish time the sender's source
stamp. SIGINT/SIGTERM finish the bag. A bag that cannot be written (bad path, full
disk) is reported once and the node keeps running and counting
(:class:`..bag.recording.Recording`), so the graph is never disturbed.
"""
import functools
import inspect
import signal
import sys
import threading
import time

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from diffbot_interception.bag import msgdefs
from diffbot_interception.bag.qos import adapt_request_qos
from diffbot_interception.bag.recording import Recording
from diffbot_interception.bag.writer import DEFAULT_CHUNK_SIZE

QUEUE_DEPTH = 1000
#: Further queued messages taken per callback: rclpy's executor costs ~0.1 ms per
#: callback, so draining the queue directly multiplies the drop-free rate.
BATCH = 100


class _WithInfo:
    """A ``(data, info)`` subscription callback that also takes the pair as one tuple.

    rclpy's executors call ``callback(data, info)``; the EventsExecutor of the Jazzy
    wheels (rclpy 7.1) calls ``callback((data, info))``.  The signature says two
    arguments, so rclpy asks for the message info either way.
    """

    __signature__ = inspect.Signature([
        inspect.Parameter('data', inspect.Parameter.POSITIONAL_ONLY),
        inspect.Parameter('info', inspect.Parameter.POSITIONAL_ONLY)])

    def __init__(self, call):
        self.call = call

    def __call__(self, *args):
        self.call(*(args if len(args) == 2 else args[0]))


class RecorderNode(Node):
    """Record topics into the bag directory ``bag_path`` (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('recorder', **kwargs)
        self._declare('bag_path', '', 'bag directory to create (bag_0.mcap, metadata.yaml)')
        self._declare('topics', Parameter.Type.STRING_ARRAY,
                      'topics to record; unset or empty: every discovered topic')
        self._declare('exclude_topics', ['/rosout', '/parameter_events'],
                      'topics never recorded when discovering')
        self._declare('compression', 'zstd', "chunk compression: 'zstd', 'lz4' or 'none'")
        self._declare('chunk_size', DEFAULT_CHUNK_SIZE, 'uncompressed chunk size [bytes]',
                      IntegerRange(from_value=1024, to_value=64 * 2**20))
        self._declare('discovery_period', 0.2, 'topic discovery period [s]',
                      FloatingPointRange(from_value=0.01, to_value=60.0))
        self._declare('flush_period', 1.0, 'finish the open chunk at least this often [s]',
                      FloatingPointRange(from_value=0.01, to_value=3600.0))
        param = self.get_parameter
        self._wanted = {t for t in self.get_parameter_or(
            'topics', Parameter('topics', value=[])).value or [] if t}
        self._excluded = set(param('exclude_topics').value)
        self._subs = {}
        self.recording = Recording(param('bag_path').value, param('compression').value,
                                   param('chunk_size').value, self.get_logger().error)
        self._discover()
        wall = Clock(clock_type=ClockType.STEADY_TIME)  # runs even when sim time stands still
        self.create_timer(param('discovery_period').value, self._discover, clock=wall)
        self.create_timer(param('flush_period').value, self.recording.flush, clock=wall)

    def _declare(self, name, default, description, num_range=None):
        desc = ParameterDescriptor(description=description)
        if isinstance(num_range, IntegerRange):
            desc.integer_range = [num_range]
        elif num_range is not None:
            desc.floating_point_range = [num_range]
        self.declare_parameter(name, default, desc)

    def _discover(self):
        for name, types in self.get_topic_names_and_types():
            if name in self._subs or (self._wanted and name not in self._wanted) or \
                    (not self._wanted and name in self._excluded):
                continue
            offers = self.get_publishers_info_by_topic(name)
            if offers:
                self._subscribe(name, types[0], offers)

    def _subscribe(self, name, type_str, offers):
        try:
            cls = msgdefs.message_class(type_str)
            self.recording.add_topic(name, type_str, offers)
        except (msgdefs.DefinitionNotFoundError, ValueError) as exc:
            self.get_logger().warning(f'not recording {name}: {exc}')
            self._subs[name] = None
            return
        qos = adapt_request_qos([o.qos_profile for o in offers], QUEUE_DEPTH)
        self._subs[name] = self.create_subscription(
            cls, name, _WithInfo(functools.partial(self._on_message, name)), qos, raw=True)
        self.get_logger().info(f'recording {name} [{type_str}]')

    def _on_message(self, topic, data, info):
        self.recording.record(topic, data, info)
        sub = self._subs[topic]
        with sub.handle:
            for _ in range(BATCH):
                taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                self.recording.record(topic, *taken)

    @property
    def counts(self):
        """Return the messages received per topic, ``{topic: count}``."""
        return self.recording.counts

    def close(self):
        """Finish the bag and log the per-topic counts (and missed messages, if any)."""
        for line in self.recording.close():
            self.get_logger().info(line)


def _drain(executor, node, quiet=0.05, limit=2.0):
    """Take what is still queued after a stop request, until ``quiet`` [s] pass idle."""
    end = time.monotonic() + limit
    while rclpy.ok() and time.monotonic() < end:
        before, start = sum(node.counts.values()), time.monotonic()
        executor.spin_once(timeout_sec=quiet)
        if sum(node.counts.values()) == before and time.monotonic() - start >= 0.9 * quiet:
            return


def main(args=None):
    """Run the recorder until SIGINT or SIGTERM, then finish the bag."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = RecorderNode()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        _drain(executor, node)
    finally:
        node.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Recorder node: every topic of the graph into a rosbag2 MCAP bag (:mod:`..bag`).

Subscribes with ``raw=True`` (CDR bytes, never deserialized) to the topics named in
``topics`` or, when that is empty, to every topic discovered (except
``exclude_topics``), with a QoS that matches the publishers' offers (transient local
for latched topics) and a deep queue. Log time is the DDS receive time (system
clock, never sim time), publish time the sender's source stamp. SIGINT/SIGTERM
finish the bag. Its settings are the ``recorder.*`` parameters of the spec table
(compression, chunks, splitting, the size cap and the free-space floor); the bag
directory and the topic lists are the node's own parameters.

Every ``recorder.discovery_period`` the node looks at each topic's publishers: a
topic that appears late is subscribed to; a publisher whose QoS the subscription
cannot match (best effort, volatile) gets a second subscription that hears every
publisher, and the first is removed once the second has matched them all (repeats
in between are dropped); a publisher of another type on a recorded topic is
reported once and not recorded (a bag holds one type per topic). A bag that cannot
be written (bad path, full disk) or reaches a limit is reported once and the node
keeps running and counting (:class:`..bag.recording.Recording`).
"""
import functools
import inspect
import sys
import time
from collections import Counter

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from diffbot_interception.bag import msgdefs
from diffbot_interception.bag.qos import adapt_request_qos, request_refuses
from diffbot_interception.bag.recording import Recording
from diffbot_interception.core.params import ConfigError, config_from_flat
from diffbot_interception.core.spec import SPEC_BY_NAME, SPECS
from diffbot_interception.nodes import recorder_diagnostics
from diffbot_interception.nodes.base import GraphNode, _descriptor
from diffbot_interception.nodes.process import run_node

QUEUE_DEPTH = 1000
#: Further queued messages taken per callback: rclpy's executor costs ~0.1 ms per
#: callback, so draining the queue directly multiplies the drop-free rate.
BATCH = 100
#: A replaced subscription stays this long after its successor matched every
#: publisher, and repeats are looked for this long after it went [s].
OVERLAP = 1.0
#: ... but no longer than this, matched or not [s].
OVERLAP_LIMIT = 10.0
OWN_PARAMETERS = ('bag_path', 'topics', 'exclude_topics', 'use_sim_time')


class _Topic:
    """One recorded topic: its type, subscription(s) and the QoS requested."""

    def __init__(self, type_str, cls, qos, sub):
        self.type, self.cls, self.qos, self.sub = type_str, cls, qos, sub
        self.old = None            # the subscription being replaced
        self.since = self.until = 0.0  # [s, monotonic] replaced at / repeats looked for until
        self.publishers = 0        # publishers of the recorded type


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


class RecorderNode(GraphNode, Node):
    """Record topics into the bag directory ``bag_path`` (see the module docstring)."""

    #: run_node's executor: the callbacks take further queued messages from their
    #: subscription's handle, which rclpy's SingleThreadedExecutor allows
    EXECUTOR = SingleThreadedExecutor

    def __init__(self, node_name: str = 'recorder', **kwargs):
        super().__init__(node_name, **kwargs)
        self.declare_parameter('bag_path', '', _plain('bag directory to create (bag_0.mcap, '
                                                      'metadata.yaml)'))
        self.declare_parameter('topics', Parameter.Type.STRING_ARRAY,
                               _plain('topics to record; unset or empty: every discovered topic'))
        self.declare_parameter('exclude_topics', ['/rosout'],
                               _plain('topics never recorded when discovering'))
        self.settings = s = self._declare_settings()
        self._wanted = {t for t in self.get_parameter_or(
            'topics', Parameter('topics', value=[])).value or [] if t}
        self._excluded = set(self.get_parameter('exclude_topics').value)
        self._topics = {}  # name -> _Topic, or None when it cannot be recorded
        self.recording = Recording(
            self.get_parameter('bag_path').value, self.get_logger().error,
            compression=s.compression, chunk_size=s.chunk_size, max_bag_size=s.max_bag_size,
            max_bag_duration=s.max_bag_duration, max_total_size=s.max_total_size,
            min_free_space=s.min_free_space, publisher_count=self.count_publishers,
            max_files=s.max_files)
        self._discover()
        wall = Clock(clock_type=ClockType.STEADY_TIME)  # runs even when sim time stands still
        self.create_timer(s.discovery_period, self._discover, clock=wall)
        self.create_timer(s.flush_period, self.recording.flush, clock=wall)
        self.diagnostics = recorder_diagnostics.attach(self)  # /diagnostics, its own module

    def _declare_settings(self):
        """Declare ``recorder.*`` from the spec table; returns the checked section.

        Raises
        ------
        ConfigError
            On a value out of range or an unknown parameter (names the key).
        """
        values = {}
        for spec in (s for s in SPECS if s.section == 'recorder'):
            try:
                self.declare_parameter(spec.name, spec.default, _descriptor(spec, live=False))
            except ParameterException as exc:
                value = self._parameter_overrides.get(spec.name)
                raise ConfigError(f'parameter {spec.name!r} = {getattr(value, "value", value)!r} '
                                  f'refused ({type(exc).__name__}); allowed '
                                  f'{spec.range_text()}') from None
            values[spec.name] = self.get_parameter(spec.name).value
        unknown = sorted(k for k in self._parameter_overrides
                         if k not in SPEC_BY_NAME and k not in OWN_PARAMETERS)
        if unknown:
            hint = f"recorder.{unknown[0]}"
            hint = f"; did you mean '{hint}'?" if hint in SPEC_BY_NAME else ''
            raise ConfigError(f'unknown parameter {unknown[0]!r} for node recorder{hint}')
        return config_from_flat(values).recorder

    def _wants(self, name):
        return name in self._wanted if self._wanted else name not in self._excluded

    def _discover(self):
        for name, _ in self.get_topic_names_and_types():
            if not self._wants(name) or (name in self._topics and self._topics[name] is None):
                continue
            offers = self.get_publishers_info_by_topic(name)
            if not offers:
                continue
            if name in self._topics:
                self._update(name, self._topics[name], offers)
            else:
                self._subscribe(name, offers)
        self._retire()

    def _subscribe(self, name, offers):
        counts = Counter(o.topic_type for o in offers)
        type_str = min(counts, key=lambda t: (-counts[t], t))  # most publishers, then by name
        mine = [o for o in offers if o.topic_type == type_str]
        try:
            cls = msgdefs.message_class(type_str)
            self.recording.add_topic(name, type_str, mine)
        except (msgdefs.DefinitionNotFoundError, ValueError) as exc:
            self.get_logger().warning(f'not recording {name}: {exc}')
            self._topics[name] = None
            return
        qos = adapt_request_qos([o.qos_profile for o in mine], QUEUE_DEPTH)
        entry = self._topics[name] = _Topic(type_str, cls, qos, self._create(name, cls, qos))
        entry.publishers = len(mine)
        self.get_logger().info(f'recording {name} [{type_str}]')
        self._check_types(name, entry, offers)

    def _create(self, name, cls, qos):
        callback = _WithInfo(functools.partial(self._on_message, name))
        return self.create_subscription(cls, name, callback, qos, raw=True)

    def _check_types(self, name, entry, offers):
        for type_str in sorted({o.topic_type for o in offers} - {entry.type}):
            if self.recording.note_other_type(name, type_str):
                self.get_logger().warning(
                    f'{name}: a publisher of type {type_str} is on this topic, which is recorded '
                    f'as {entry.type}; its messages are not recorded (one type per topic)')

    def _update(self, name, entry, offers):
        """A recorded topic: report other types; subscribe again if a QoS is not matched."""
        self._check_types(name, entry, offers)
        mine = [o.qos_profile for o in offers if o.topic_type == entry.type]
        entry.publishers = len(mine)
        if entry.old is not None or not request_refuses(entry.qos, mine):
            return
        qos = adapt_request_qos(mine, QUEUE_DEPTH)
        self.recording.start_overlap(name)
        entry.old, entry.sub, entry.qos = entry.sub, self._create(name, entry.cls, qos), qos
        entry.since = time.monotonic()
        self.get_logger().info(
            f'{name}: a publisher offers QoS the subscription cannot match; subscribing again '
            f'({qos.reliability.name.lower()}, {qos.durability.name.lower()})')

    def _retire(self):
        """Remove replaced subscriptions once their successors hear every publisher."""
        now = time.monotonic()
        for name, entry in self._topics.items():
            if entry is None:
                continue
            if entry.old is not None and now - entry.since >= OVERLAP and (
                    entry.sub.get_publisher_count() >= entry.publishers
                    or now - entry.since >= OVERLAP_LIMIT):
                self._drain(name, entry.old)
                self.destroy_subscription(entry.old)
                entry.old, entry.until = None, now + OVERLAP
            elif entry.until and now >= entry.until:
                self.recording.end_overlap(name)
                entry.until = 0.0

    def _on_message(self, topic, data, info):
        self.recording.record(topic, data, info)
        entry = self._topics[topic]
        for sub in (entry.sub, entry.old):
            if sub is not None:
                self._drain(topic, sub)

    def _drain(self, topic, sub):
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

    def drain(self, executor, quiet=0.05, limit=0.5):
        """Take what is still queued after a stop request, until ``quiet`` [s] pass idle.

        A live robot driver keeps publishing, so the queue may never run idle: ``limit`` [s]
        ends the drain well inside bringup's grace period (supervisor.GRACE, 1.2 s), leaving
        the rest of it to finish the bag.
        """
        end = time.monotonic() + limit
        while rclpy.ok(context=self.context) and time.monotonic() < end:
            before, start = sum(self.counts.values()), time.monotonic()
            executor.spin_once(timeout_sec=quiet)
            if sum(self.counts.values()) == before and time.monotonic() - start >= 0.9 * quiet:
                return

    def close(self):
        """Finish the bag and log the per-topic counts (and missed messages, if any)."""
        for line in self.recording.close():
            self.get_logger().info(line)

    before_stop = close


def _plain(description):
    return ParameterDescriptor(description=description)


def main(args=None):
    """Run the recorder until SIGINT or SIGTERM, then finish the bag; 2 on a bad parameter."""
    return run_node(RecorderNode, sys.argv if args is None else args)


if __name__ == '__main__':
    sys.exit(main())

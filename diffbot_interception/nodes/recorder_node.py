"""Recorder node: every topic of the graph into a rosbag2 MCAP bag (:mod:`..bag`).

Subscribes with ``raw=True`` (CDR bytes, never deserialized) to the topics named in
``topics`` or, when that is empty, to every topic discovered (except
``exclude_topics``), with a QoS that matches the publishers' offers (transient local
for latched topics) and a deep queue. Log time is the DDS receive time (system
clock, never sim time), publish time the sender's source stamp. SIGINT/SIGTERM
finish the bag. Its settings are the ``recorder.*`` parameters of the spec table
(compression, chunks, splitting, the size cap and the free-space floor); the bag
directory and the topic lists are the node's own parameters.

Every ``recorder.discovery_period`` the node looks at each topic's publishers: late
topics are subscribed to, a publisher whose QoS the subscription cannot match gets a
second subscription, a publisher of another type is reported once and not recorded
(:mod:`.recorder_topics` holds the subscriptions). A bag that cannot be written (bad
path, full disk) or reaches a limit is reported once and the node keeps running and
counting (:class:`..bag.recording.Recording`); its /diagnostics are
:mod:`.recorder_diagnostics`.
"""
import sys
import time

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from diffbot_interception.bag.recording import Recording
from diffbot_interception.core.params import ConfigError, config_from_flat
from diffbot_interception.core.spec import SPEC_BY_NAME, SPECS
from diffbot_interception.nodes import recorder_diagnostics
from diffbot_interception.nodes.base import GraphNode, _descriptor
from diffbot_interception.nodes.process import run_node
from diffbot_interception.nodes.recorder_topics import RecordedTopics

OWN_PARAMETERS = ('bag_path', 'topics', 'exclude_topics', 'use_sim_time')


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
        self.recording = Recording(
            self.get_parameter('bag_path').value, self.get_logger().error,
            compression=s.compression, chunk_size=s.chunk_size, max_bag_size=s.max_bag_size,
            max_bag_duration=s.max_bag_duration, max_total_size=s.max_total_size,
            min_free_space=s.min_free_space, publisher_count=self.count_publishers,
            max_files=s.max_files)
        wanted = {t for t in self.get_parameter_or(
            'topics', Parameter('topics', value=[])).value or [] if t}
        self._topics = RecordedTopics(self, self.recording, wanted,
                                      set(self.get_parameter('exclude_topics').value))
        self._topics.discover()
        wall = Clock(clock_type=ClockType.STEADY_TIME)  # runs even when sim time stands still
        self.create_timer(s.discovery_period, self._topics.discover, clock=wall)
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

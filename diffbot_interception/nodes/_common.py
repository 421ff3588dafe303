"""What every node shares: parameters from the spec table, message conversions, main().

Nodes declare the parameters of the sections they use, with descriptors generated from
:data:`diffbot_interception.core.spec.SPECS` (description, unit, range), read the same
params YAML file as the core, and validate with the core's checker, so a bad value is
refused at start with a message naming the key.
"""
from __future__ import annotations

import math
import os
import signal
import sys

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from ..cdr import decoder
from ..core.params import ConfigError, check_value, config_from_flat
from ..core.spec import SPEC_BY_NAME, SPECS
from ..core.timebase import scenario_start_ns, seconds

#: Default domain of a node started on its own (bringup picks one per run).
DEFAULT_DOMAIN_ID = '42'

#: one warning of a kind at most this often [s] (rclpy's throttle: one budget per call site)
WARN_PERIOD = 2.0

DATA_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _descriptor(spec) -> ParameterDescriptor:
    desc = ParameterDescriptor(description=f'{spec.description} [{spec.unit}]; allowed '
                               f'{spec.range_text()}', dynamic_typing=True)
    if spec.kind == 'float' and not spec.allow_nan and spec.lo is not None and spec.hi is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=float(spec.lo),
                                                        to_value=float(spec.hi), step=0.0)]
    return desc


class ConfiguredNode(Node):
    """A Node whose parameters are the spec sections ``SECTIONS`` (plus ``ros``).

    Subclasses take ``node_name`` and rclpy.node.Node's keyword arguments (``namespace``,
    ``context``, ``parameter_overrides``, ``cli_args``...), as the composable nodes of
    ros2/demos do, so that several can share one process and one executor.
    """

    SECTIONS: tuple[str, ...] = ()

    def __init__(self, name: str, **kwargs):
        super().__init__(name, **kwargs)
        sections = set(self.SECTIONS) | {'ros'}
        self._specs = [s for s in SPECS if s.section in sections]
        for spec in self._specs:
            default = list(spec.default) if spec.kind == 'float_array' else spec.default
            try:
                self.declare_parameter(spec.name, default, _descriptor(spec))
            except ParameterException as exc:
                value = self._parameter_overrides.get(spec.name)
                raise ConfigError(f'parameter {spec.name!r} = {getattr(value, "value", value)!r} '
                                  f'refused ({type(exc).__name__}); allowed {spec.range_text()}') from None
        self.published: dict[str, int] = {}
        unknown = sorted(k for k in self._parameter_overrides
                         if k not in SPEC_BY_NAME and k != 'use_sim_time')
        if unknown:
            raise ConfigError(f'unknown parameter {unknown[0]!r} for node {name}')
        values = {s.name: self._value(s.name) for s in self._specs}
        self.cfg = config_from_flat(values)
        self.add_on_set_parameters_callback(self._on_set)
        ros = self.cfg.ros
        self.t0_ns = scenario_start_ns(ros, self.get_clock().now().nanoseconds)
        # the first log call of a process takes tens of ms: make it now, not mid-run
        self.get_logger().info(f'{name}: {ros.mode} mode, parameters read')

    def publisher(self, msg_type, topic: str, qos):
        """A publisher that counts what it sends (logged at shutdown, read by the soak)."""
        return CountingPublisher(self.create_publisher(msg_type, topic, qos), topic, self.published)

    def subscription(self, msg_type, topic: str, callback, qos):
        """A subscription whose callback gets a view decoded from the raw CDR (:mod:`..cdr`).

        The view has the message's attribute paths; it costs a tenth of rclpy's message
        objects (an Odometry: 4 us instead of 50 us), most of a lockstep step otherwise.
        """
        if os.environ.get(DECODE_VAR) == 'rclpy':  # A/B runs: rclpy's message objects
            return self.create_subscription(msg_type, topic, callback, qos)
        decode = decoder(msg_type)
        return self.create_subscription(msg_type, topic, lambda data: callback(decode(data)),
                                        qos, raw=True)

    def log_counts(self) -> None:
        counts = ', '.join(f'{t}={n}' for t, n in sorted(self.published.items()))
        self.get_logger().info(f'published: {counts}')

    def _value(self, name):
        value = self.get_parameter(name).value
        return list(value) if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') else value

    def _on_set(self, params) -> SetParametersResult:
        for p in params:
            spec = SPEC_BY_NAME.get(p.name)
            if spec is None:
                continue
            try:
                check_value(spec, list(p.value) if hasattr(p.value, '__len__') and
                            not isinstance(p.value, str) else p.value)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            return SetParametersResult(successful=False,
                                       reason=f'{p.name} is read at start; restart the node to change it')
        return SetParametersResult(successful=True)

    def publish_period(self) -> float:
        """realtime: period [s] of odom and reference, ros.odom_rate or the control period."""
        rate = self.cfg.ros.odom_rate
        return 1.0 / rate if rate > 0.0 else self.cfg.scenario.dt_control

    def scenario_time(self, stamp_ns: int) -> float:
        """Scenario time t [s] of a stamp: sim time in lockstep, since ros.start_time otherwise."""
        return seconds(stamp_ns - self.t0_ns)


class StampPairs:
    """lockstep: pairs two inputs (side 0 and side 1) that carry the same stamp.

    ``offer`` returns ``(value_0, value_1)`` once both sides of a stamp are in, else
    None; at most ``pending`` unmatched stamps are kept per side (oldest dropped).
    """

    def __init__(self, pending: int = 50):
        self.sides, self.pending = ({}, {}), pending

    def offer(self, side: int, t_ns: int, value):
        other = self.sides[1 - side]
        if t_ns in other:
            match = other.pop(t_ns)
            return (value, match) if side == 0 else (match, value)
        mine = self.sides[side]
        mine[t_ns] = value
        while len(mine) > self.pending:
            mine.pop(next(iter(mine)))
        return None


class CountingPublisher:
    """Wraps an rclpy publisher; ``counts[topic]`` is the number of messages sent."""

    def __init__(self, pub, topic, counts):
        self.pub, self.topic, self.counts = pub, topic, counts
        counts.setdefault(topic, 0)

    def publish(self, msg) -> None:
        self.pub.publish(msg)
        self.counts[self.topic] += 1

    def get_subscription_count(self) -> int:
        return self.pub.get_subscription_count()


def all_finite(*values) -> bool:
    return all(math.isfinite(v) for v in values)


#: environment variable: 'rclpy' makes the nodes' subscriptions deserialize with rclpy (A/B runs)
DECODE_VAR = 'DIFFBOT_DECODE'
#: environment variable that picks the executor: 'events' (default) or 'single' (A/B runs)
EXECUTOR_VAR = 'DIFFBOT_EXECUTOR'


def make_executor():
    """rclpy's EventsExecutor where available (several times faster per callback).

    ``DIFFBOT_EXECUTOR=single`` picks rclpy's SingleThreadedExecutor instead (for
    comparisons; an unknown value is a one-line error).
    """
    choice = os.environ.get(EXECUTOR_VAR, 'events')
    if choice not in ('events', 'single'):
        raise ConfigError(f'{EXECUTOR_VAR}={choice!r}: allowed events, single')
    try:
        if choice == 'events':
            from rclpy.experimental import EventsExecutor
            return EventsExecutor()
    except ImportError:  # pragma: no cover - older rclpy
        pass
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor()


def apply_discovery_defaults() -> None:
    """The discovery defaults of every process of the graph (nodes, recorder, replay).

    Localhost-only discovery unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is set, so that
    nothing on the network can drive the robot by accident.
    """
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', DEFAULT_DOMAIN_ID)


def run_node(factory, argv=None) -> int:
    """The main() of every node: localhost-only defaults, clean SIGINT/SIGTERM, exit codes.

    rclpy's own signal handler is replaced so that a node can act before the context
    goes down (the controller publishes a final zero command).  Exit 0 on a clean stop
    or when the node reports ``finished``; 2 on a configuration error.
    """
    apply_discovery_defaults()
    rclpy.init(args=sys.argv if argv is None else argv,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = {'signal': None}

    def handler(signum, _frame):
        stop['signal'] = signum

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    try:
        node = factory()
        executor = make_executor()
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor.add_node(node)
    try:
        while stop['signal'] is None and not getattr(node, 'finished', False):
            executor.spin_once(timeout_sec=0.05)
    finally:
        if hasattr(node, 'on_shutdown'):
            node.on_shutdown()
        node.log_counts()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0

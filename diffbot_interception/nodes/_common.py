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
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from diffbot_interception.cdr import decoder
from diffbot_interception.core.params import ConfigError, config_from_flat
from diffbot_interception.core.spec import SPEC_BY_NAME, SPECS
from diffbot_interception.core.timebase import NS_PER_S, scenario_start_ns, seconds
from diffbot_interception.progress import ProgressWriter
from diffbot_interception.rosenv import ArgumentError, check_qos_override
from diffbot_interception.nodes._lifeline import tie_to_supervisor
from diffbot_interception.nodes.diagnostics import Diagnostics
from diffbot_interception.nodes.live_params import LiveParameters

#: rclpy's QoSOverridingOptions declare these (``qos_overrides./odom.subscription.depth``...)
QOS_OVERRIDES = 'qos_overrides.'

#: one warning of a kind at most this often [s] (rclpy's throttle: one budget per call site)
WARN_PERIOD = 2.0

DATA_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _descriptor(spec, live: bool) -> ParameterDescriptor:
    """The spec entry as a descriptor: meaning, unit, range; ``read_only`` unless ``live``."""
    when = 'changes at run time' if live else 'read-only: read at start'
    desc = ParameterDescriptor(description=f'{spec.description} [{spec.unit}]; allowed '
                               f'{spec.range_text()}; {when}', dynamic_typing=True,
                               read_only=not live)
    if spec.kind == 'float' and not spec.allow_nan and spec.lo is not None and spec.hi is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=float(spec.lo),
                                                        to_value=float(spec.hi), step=0.0)]
    return desc


class ConfiguredNode(Node):
    """A Node whose parameters are the spec sections ``SECTIONS`` (plus ``ros``).

    Subclasses take ``node_name`` and rclpy.node.Node's keyword arguments (``namespace``,
    ``context``, ``parameter_overrides``, ``cli_args``...), as the composable nodes of
    ros2/demos do, so that several can share one process and one executor.

    Runtime parameters (:mod:`.live_params`): the spec's ``runtime`` entries of the
    sections ``LIVE`` may change while running; ``pack(cfg)`` gives the packed vectors
    they go into, and the node calls ``self.live.apply(stamp)`` at each sample.
    Diagnostics (:mod:`.diagnostics`): inputs made with :meth:`subscription` and outputs
    made with :meth:`publisher` are counted; ``diagnose`` adds the node's own checks.
    """

    SECTIONS: tuple[str, ...] = ()
    LIVE: tuple[str, ...] = ()

    def __init__(self, name: str, **kwargs):
        super().__init__(name, **kwargs)
        sections = set(self.SECTIONS) | {'ros'}
        self._specs = [s for s in SPECS if s.section in sections]
        for spec in self._specs:
            default = list(spec.default) if spec.kind == 'float_array' else spec.default
            live = spec.runtime and spec.section in self.LIVE
            try:
                self.declare_parameter(spec.name, default, _descriptor(spec, live))
            except ParameterException as exc:
                value = self._parameter_overrides.get(spec.name)
                raise ConfigError(f'parameter {spec.name!r} = {getattr(value, "value", value)!r} '
                                  f'refused ({type(exc).__name__}); allowed {spec.range_text()}') from None
        self.published: dict[str, int] = {}
        self.latest_stamps: dict[str, int] = {}  # per topic [ns], for bringup's stall watch
        unknown = sorted(k for k in self._parameter_overrides if k not in SPEC_BY_NAME and
                         k != 'use_sim_time' and not k.startswith(QOS_OVERRIDES))
        if unknown:
            raise ConfigError(f'unknown parameter {unknown[0]!r} for node {name}')
        self._check_qos_overrides()
        values = {s.name: self._value(s.name) for s in self._specs}
        self.cfg = config_from_flat(values)
        self.live = LiveParameters(self, self.pack)
        self.diagnostics = Diagnostics(self, self._diagnose, self.published)
        ros = self.cfg.ros
        self.t0_ns = scenario_start_ns(ros, self.get_clock().now().nanoseconds)
        # the first log call of a process takes tens of ms: make it now, not mid-run
        self.get_logger().info(f'{name}: {ros.mode} mode, parameters read')

    def publisher(self, msg_type, topic: str, qos, **kwargs):
        """A publisher that counts what it sends (logged at shutdown, read by the soak) and
        keeps its latest stamp; ``kwargs`` go to ``create_publisher``."""
        return CountingPublisher(self.create_publisher(msg_type, topic, qos, **kwargs), topic,
                                 self.published, self.latest_stamps)

    def _check_qos_overrides(self) -> None:
        """Refuse a malformed ``qos_overrides.*`` parameter or value before any topic is
        created (rclpy would raise mid-construction); one for a topic this node does not
        use is left alone, as ROS does, so that one ``/**`` file serves every node."""
        for key, param in self._parameter_overrides.items():
            if key.startswith(QOS_OVERRIDES):
                try:
                    check_qos_override(key, getattr(param, 'value', param))
                except ArgumentError as exc:
                    raise ConfigError(str(exc)) from None

    def subscription(self, msg_type, topic: str, callback, qos, **kwargs):
        """A subscription whose messages are counted (input rate on /diagnostics) and whose
        callback gets a view decoded from the raw CDR (:mod:`..cdr`); ``kwargs`` go to
        ``create_subscription`` (e.g. ``qos_overriding_options``).

        The view has the message's attribute paths; it costs a tenth of rclpy's message
        objects (an Odometry: 4 us instead of 50 us), most of a lockstep step otherwise.
        """
        counted = self.diagnostics.counted(topic, callback)
        if os.environ.get(DECODE_VAR) == 'rclpy':  # A/B runs: rclpy's message objects
            return self.create_subscription(msg_type, topic, counted, qos, **kwargs)
        decode = decoder(msg_type)
        return self.create_subscription(msg_type, topic, lambda data: counted(decode(data)),
                                        qos, raw=True, **kwargs)

    def pack(self, cfg) -> dict:
        """``{attribute: packed vector}`` computed from ``cfg`` (runtime parameters go there)."""
        return {}

    def diagnose(self, d) -> tuple:
        """The node's own checks and values for /diagnostics (see Diagnostics)."""
        return [], {}

    def _diagnose(self, d) -> tuple:
        checks, values = self.diagnose(d)
        values.update({'parameter changes applied': self.live.applied,
                       'parameter sets refused': self.live.refused})
        return checks, values

    def log_counts(self) -> None:
        counts = ', '.join(f'{t}={n}' for t, n in sorted(self.published.items()))
        self.get_logger().info(f'published: {counts}')

    def _value(self, name):
        value = self.get_parameter(name).value
        return list(value) if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') else value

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
    """Wraps an rclpy publisher; ``counts[topic]`` is the number of messages sent,
    ``stamps[topic]`` the latest stamp [ns] (the header's, or ``stamp_ns`` for a message
    without one)."""

    def __init__(self, pub, topic, counts, stamps=None):
        self.pub, self.topic, self.counts = pub, topic, counts
        self.stamps = {} if stamps is None else stamps
        counts.setdefault(topic, 0)

    def publish(self, msg, stamp_ns: int | None = None) -> None:
        self.pub.publish(msg)
        self.counts[self.topic] += 1
        header = getattr(msg, 'header', None)
        if header is not None:
            stamp_ns = header.stamp.sec * NS_PER_S + header.stamp.nanosec
        if stamp_ns is not None:
            self.stamps[self.topic] = stamp_ns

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
    nothing on the network can drive the robot by accident.  ``ROS_DOMAIN_ID`` is the
    user's (unset: ROS's default domain 0).
    """
    if not os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').strip():
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def run_node(factory, argv=None) -> int:
    """The main() of every node: localhost-only defaults, clean SIGINT/SIGTERM, exit codes.

    rclpy's own signal handler is replaced so that a node can act before the context
    goes down (the controller publishes a final zero command).  The node class may name
    its executor (``EXECUTOR``, default :func:`make_executor`), take what is still queued
    after the stop (``drain(executor)``) and finish its work (``on_shutdown()``).  Started
    by bringup, the node also stops when bringup dies (:mod:`._lifeline`) and reports its
    progress (:mod:`..progress`).  Exit 0 on a clean stop or when the node reports
    ``finished`` (then its ``exit_code``, if it has one); 2 on a configuration error.
    """
    apply_discovery_defaults()
    rclpy.init(args=sys.argv if argv is None else argv,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = {'signal': None}

    def handler(signum, _frame):
        stop['signal'] = signum

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    watch = tie_to_supervisor()
    try:
        node = factory()
        executor = getattr(factory, 'EXECUTOR', make_executor)()
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    progress = ProgressWriter.from_env(node.get_name())
    executor.add_node(node)
    try:
        while stop['signal'] is None and not getattr(node, 'finished', False):
            executor.spin_once(timeout_sec=0.05)
            if watch is not None and watch.lost():
                break
            if progress is not None and hasattr(node, 'latest_stamps'):
                progress.maybe_write(node.latest_stamps)
        if hasattr(node, 'drain'):
            node.drain(executor)
    finally:
        if hasattr(node, 'on_shutdown'):
            node.on_shutdown()
        if hasattr(node, 'log_counts'):
            node.log_counts()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return getattr(node, 'exit_code', 0)

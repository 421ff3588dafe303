"""The nodes' base classes: the hooks their process calls, and parameters from the spec.

- :class:`GraphNode`: the optional hooks :func:`.process.run_node` and the composed
  process call on every node of the graph (the recorder included), with their defaults.
  Named so that they do not collide with rclpy's lifecycle callbacks (``on_configure``,
  ``on_activate``, ``on_shutdown``...).
- :class:`ConfiguredNode`: a node whose parameters are spec sections; it declares them
  with descriptors generated from :data:`diffbot_interception.core.spec.SPECS`
  (description, unit, range), reads the same params YAML file as the core, and validates
  with the core's checker, so a bad value is refused at start with a message naming the
  key.  Message conversions live in :mod:`diffbot_interception.wire`.
"""
from __future__ import annotations

import os

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node

from diffbot_interception.contract import ArgumentError, check_qos_override
from diffbot_interception.core.params import ConfigError, config_from_flat
from diffbot_interception.core.spec import SPEC_BY_NAME, SPECS
from diffbot_interception.core.timebase import scenario_start_ns, seconds
from diffbot_interception.nodes.diagnostics import Diagnostics
from diffbot_interception.nodes.live_params import LiveParameters
from diffbot_interception.nodes.topics import DECODE_VAR, QOS_OVERRIDES, CountingPublisher
from diffbot_interception.wire.cdr import decoder


class GraphNode:
    """The hooks a graph process calls on its nodes, with their defaults (a mixin of Node).

    Attributes
    ----------
    finished : bool
        True once the node has done its work (the plant at the scenario's end, a path's
        goal reached): its process then stops with ``exit_code``.
    exit_code : int
        The process's exit code once ``finished`` (0 unless the node says otherwise).
    latest_stamps : dict
        ``{topic: latest stamp [ns]}`` of what it published, for bringup's stall watch
        (None: the node takes no part in it).
    """

    EXECUTOR = None   # the executor class the node needs (None: the process's default)
    finished = False
    exit_code = 0
    latest_stamps: dict | None = None

    def drain(self, executor) -> None:
        """After the stop: take what is still queued (the recorder)."""

    def before_stop(self) -> None:
        """Last work before the node is destroyed (the controller's final zero, the
        recorder closing its bag)."""

    def log_counts(self) -> None:
        """Log what the node sent."""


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


class ConfiguredNode(GraphNode, Node):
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
    OWN_PARAMETERS: tuple[str, ...] = ('use_sim_time',)  # not the spec's (rclpy's, managed.py's)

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
                         k not in self.OWN_PARAMETERS and not k.startswith(QOS_OVERRIDES))
        if unknown:
            raise ConfigError(f'unknown parameter {unknown[0]!r} for node {name}')
        self._check_qos_overrides()
        values = {s.name: self._value(s.name) for s in self._specs}
        self.cfg = config_from_flat(values)
        self.live = LiveParameters(self, self.pack)
        self.diagnostics = Diagnostics(self, self._diagnose, self.published)
        standing = self._parameter_overrides.get('navigation.standing')  # bringup gives it to all
        self.diagnostics.standing = bool(getattr(standing, 'value', False))
        ros = self.cfg.ros
        now_ns = self.get_clock().now().nanoseconds
        self.t0_ns = scenario_start_ns(ros, now_ns)
        if ros.mode == 'realtime' and self.t0_ns > now_ns:  # bringup's start-up delay ahead
            self.diagnostics.start_ns = self.t0_ns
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



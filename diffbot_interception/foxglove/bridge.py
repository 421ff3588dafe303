"""The rclpy side of the live Foxglove bridge: the graph's topics as Foxglove channels.

Every ``period`` the graph is scanned: each topic with a publisher and a message type that
imports here is advertised as a channel (``cdr`` messages, its ``ros2msg`` schema being the
full concatenated definition :mod:`..bag.msgdefs` builds for MCAP, as rosbag2 and
foxglove_bridge give it); a type not installed is reported once as skipped; a topic whose
publishers are gone is unadvertised.  A topic is subscribed only while a client subscribes to
its channel (as foxglove_bridge does), with ``raw=True``: the CDR bytes go to the client
unparsed, with the publishers' durability (a latched topic stays latched) and best-effort
delivery for the others, so a slow client never holds up a publisher.  With ``sim_time``
``/clock`` drives the protocol's time (``broadcast_time``) and every message's log time.

The SDK calls the listener from its own threads: subscribe / unsubscribe requests are queued
for the spinning thread (:meth:`Bridge.serve_requests`), parameter requests go to
:class:`.params.ParameterGateway`.
"""
from __future__ import annotations

import queue
import struct
import time

import foxglove
from rcl_interfaces.msg import ParameterEvent
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from diffbot_interception.bag.msgdefs import DefinitionNotFoundError, canonical_type, full_definition, message_class
from diffbot_interception.foxglove.params import to_foxglove

CLOCK = '/clock'
DEPTH = 25
STREAM = QoSProfile(depth=DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT,
                    history=HistoryPolicy.KEEP_LAST)
_CLOCK_CDR = struct.Struct('<iI')  # rosgraph_msgs/Clock after the 4-byte CDR header


def clock_ns(data: bytes) -> int:
    """Time [ns] of a serialized rosgraph_msgs/Clock (little- or big-endian CDR)."""
    sec, nsec = (_CLOCK_CDR if data[1] & 1 else struct.Struct('>iI')).unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


class Topic:
    """One advertised topic: its channel, the clients on it and (while any) its subscription."""

    def __init__(self, name: str, type_name: str, channel):
        self.name, self.type_name, self.channel = name, type_name, channel
        self.clients: set[int] = set()
        self.subscription = None


def parameter_updates(event, watched) -> list:
    """The Foxglove parameters of a rcl_interfaces ParameterEvent whose names are ``watched``."""
    out = []
    for param in [*event.new_parameters, *event.changed_parameters]:
        name = f'{event.node}.{param.name}'
        if name in watched:
            value = to_foxglove(name, param.value)
            if value is not None:
                out.append(value)
    return out


class Listener(foxglove.websocket.ServerListener):
    """The SDK's callbacks: (un)subscriptions go to ``bridge.client_subscribed(client id,
    channel id, bool)``, parameter requests to the gateway."""

    def __init__(self, bridge, gateway):
        self.bridge, self.gateway = bridge, gateway
        self.server = None  # set once started: statuses and parameter updates go through it

    def on_subscribe(self, client, channel) -> None:
        self.bridge.client_subscribed(client.id, channel.id, True)

    def on_unsubscribe(self, client, channel) -> None:
        self.bridge.client_subscribed(client.id, channel.id, False)

    def on_get_parameters(self, client, param_names, request_id=None):
        values, errors = self.gateway.get(list(param_names))
        self._report(errors)
        return values

    def on_set_parameters(self, client, parameters, request_id=None):
        values, errors = self.gateway.set([(p.name, p.get_value()) for p in parameters])
        self._report(errors)
        return values

    def on_parameters_subscribe(self, param_names) -> None:
        self.bridge.watched_parameters.update(param_names)

    def on_parameters_unsubscribe(self, param_names) -> None:
        self.bridge.watched_parameters.difference_update(param_names)

    def _report(self, errors) -> None:
        for text in errors:
            self.bridge.get_logger().warning(text)
            if self.server is not None:
                self.server.publish_status(text, foxglove.StatusLevel.Error)


class Bridge(Node):
    """Advertise the graph's topics on ``channels`` (a foxglove.Context) and forward them;
    ``kwargs`` go to rclpy's Node (``context``...)."""

    def __init__(self, channels, sim_time: bool, period: float = 1.0,
                 node_name: str = 'foxglove_live', **kwargs):
        super().__init__(node_name, **kwargs)
        self.fox_context, self.sim_time = channels, sim_time
        self.server = None
        self.topics: dict[str, Topic] = {}
        self.by_channel: dict[int, Topic] = {}
        self.skipped: set[tuple[str, str]] = set()
        self.requests: queue.Queue = queue.Queue()
        self.watched_parameters: set[str] = set()
        self.now_ns = 0  # latest /clock [ns] (sim time)
        self.forwarded = 0
        if sim_time:
            self.create_subscription(Clock, CLOCK, self._on_clock, STREAM, raw=True)
        self.create_subscription(ParameterEvent, '/parameter_events', self._on_parameter_event,
                                 QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.scan()
        self.create_timer(period, self.scan)

    # --------------------------------------------------------------------- the graph's topics
    def scan(self) -> None:
        """Advertise new topics, unadvertise those whose publishers are gone."""
        seen = set()
        for name, types in self.get_topic_names_and_types():
            if self.count_publishers(name) == 0:
                continue
            seen.add(name)
            if name not in self.topics:
                self._advertise(name, types)
        for name in [n for n in self.topics if n not in seen]:
            self._unadvertise(self.topics.pop(name))

    def _advertise(self, name: str, types) -> None:
        type_name = canonical_type(types[0])
        if len(types) > 1 and (name, 'types') not in self.skipped:
            self.skipped.add((name, 'types'))
            self.get_logger().warning(f'{name} has types {", ".join(types)}: bridging {type_name}')
        try:
            message_class(type_name)
            schema = foxglove.Schema(name=type_name, encoding='ros2msg',
                                     data=full_definition(type_name).encode())
        except (DefinitionNotFoundError, ValueError, OSError) as exc:
            if (name, type_name) not in self.skipped:
                self.skipped.add((name, type_name))
                self.get_logger().warning(f'skipped {name} ({type_name}): not installed here '
                                          f'({exc})')
            return
        channel = foxglove.Channel(name, schema=schema, message_encoding='cdr',
                                   context=self.fox_context)
        topic = self.topics[name] = Topic(name, type_name, channel)
        self.by_channel[channel.id()] = topic
        self.get_logger().info(f'advertised {name} ({type_name})')

    def _unadvertise(self, topic: Topic) -> None:
        self._unsubscribe_all(topic)
        self.by_channel.pop(topic.channel.id(), None)
        topic.channel.close()
        self.get_logger().info(f'unadvertised {topic.name}: no publisher left')

    # ------------------------------------------------------------------ client subscriptions
    def client_subscribed(self, client: int, channel_id: int, on: bool) -> None:
        """From the SDK's thread: queued for :meth:`serve_requests`."""
        self.requests.put(('subscribe' if on else 'unsubscribe', client, channel_id))

    def serve_requests(self) -> None:
        """Apply what the SDK's threads queued (called by the spinning thread only)."""
        while True:
            try:
                what, client, channel_id = self.requests.get_nowait()
            except queue.Empty:
                return
            topic = self.by_channel.get(channel_id)
            if topic is None:
                continue
            if what == 'subscribe':
                topic.clients.add(client)
                if topic.subscription is None and not (self.sim_time and topic.name == CLOCK):
                    topic.subscription = self.create_subscription(
                        message_class(topic.type_name), topic.name, self._forwarder(topic),
                        self._qos(topic.name), raw=True)
            else:
                topic.clients.discard(client)
                if not topic.clients:
                    self._unsubscribe_all(topic)

    def _unsubscribe_all(self, topic: Topic) -> None:
        topic.clients.clear()
        if topic.subscription is not None:
            self.destroy_subscription(topic.subscription)
            topic.subscription = None

    def _qos(self, name: str) -> QoSProfile:
        """Latched when every publisher is (transient local), else best effort."""
        infos = self.get_publishers_info_by_topic(name)
        if infos and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                         for i in infos):
            return QoSProfile(depth=max(1, len(infos)), reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL,
                              history=HistoryPolicy.KEEP_LAST)
        return STREAM

    def _forwarder(self, topic: Topic):
        log = topic.channel.base.log  # the SDK's own; Channel.log only adds type checks
        sim_time = self.sim_time

        def forward(data: bytes) -> None:
            log(data, self.now_ns if sim_time else time.time_ns())
            self.forwarded += 1
        return forward

    def _on_clock(self, data: bytes) -> None:
        self.now_ns = clock_ns(data)
        if self.server is not None:
            self.server.broadcast_time(self.now_ns)
        topic = self.topics.get(CLOCK)
        if topic is not None and topic.clients:
            topic.channel.log(data, log_time=self.now_ns)
            self.forwarded += 1

    # ------------------------------------------------------------------------- parameters
    def _on_parameter_event(self, event) -> None:
        """Changed values of watched parameters go to the clients that watch them."""
        if self.server is None or not self.watched_parameters:
            return
        out = parameter_updates(event, self.watched_parameters)
        if out:
            self.server.publish_parameter_values(out)

"""The live Foxglove view inside the composed process: the recorder's stream, tapped.

``bringup --foxglove`` on a composed graph that records every topic (the default in
simulation) serves Foxglove from the composed process itself instead of a bridge process:
the recorder already takes every topic's CDR bytes (:class:`..bag.recording.Recording`), and
each message it records is handed to :meth:`Tap.message`, which passes it to the SDK's server
(one call; the SDK sends on its own threads) only while a client subscribes to that channel.
A second DDS reader per topic in another process cost the lockstep graph 15 % more CPU per
step, and the bridge process and the client a core it needed (benchmarks/bench_foxglove.py).

It keeps what the bridge process promises: every recorded topic (every topic of the graph
but ``/rosout``, as the bag) is a channel with its ``ros2msg`` schema, added as the recorder
discovers it and removed while it has no publisher; a latched topic's last message goes to
each client that subscribes; parameters go through the nodes' own services
(:class:`.params.ParameterGateway`), their changes to the clients that watch them from
``/parameter_events``; with ``sim_time`` ``/clock`` is the protocol's time and every
message's log time.  While a client subscribes to a topic, the tap holds a DDS reader on it
on a node no executor spins (nothing is taken from it: it only counts, so that the plant's
start gate, ``ros.wait_for_subscribers``, sees the view as it sees the bridge process).
"""
from __future__ import annotations

import queue
import time

import foxglove
from rcl_interfaces.msg import ParameterEvent
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from diffbot_interception.bag.msgdefs import DefinitionNotFoundError, full_definition, message_class
from diffbot_interception.foxglove.bridge import CLOCK, clock_ns, parameter_updates

PARAMETER_EVENTS = '/parameter_events'
SERVE_PERIOD = 0.1  # [s] subscriptions and latched re-sends are served this often
SCAN_PERIOD = 1.0  # [s] topics without publishers are looked for this often
#: the placeholder readers: one message kept, never taken
PRESENCE = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                      history=HistoryPolicy.KEEP_LAST)


def latched(offers) -> bool:
    return bool(offers) and all(o.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                for o in offers)


class Tap:
    """Recorded messages to Foxglove channels on ``context`` (see the module docstring).

    ``node`` (spun by the composed executor) holds the timers; ``idle`` (never spun) the
    placeholder readers.  The Listener calls :meth:`client_subscribed` from the SDK's threads.
    """

    def __init__(self, node: Node, idle: Node, context, sim_time: bool):
        self.node, self.idle, self.fox_context, self.sim_time = node, idle, context, sim_time
        self.server = None
        self.types: dict[str, tuple[str, bool]] = {}  # topic -> (type, latched)
        self.channels: dict[str, foxglove.Channel] = {}
        self.logs: dict[str, object] = {}  # topic -> the channel's log (while a client is on)
        self.by_channel: dict[int, str] = {}
        self.clients: dict[str, set[int]] = {}
        self.last: dict[str, bytes] = {}  # latched topics: the message a new client gets
        self.presence: dict[str, object] = {}
        self.requests: queue.Queue = queue.Queue()
        self.watched_parameters: set[str] = set()
        self.now_ns = 0
        self.forwarded = 0
        node.create_timer(SERVE_PERIOD, self.serve_requests)
        node.create_timer(SCAN_PERIOD, self.scan)

    def get_logger(self):
        return self.node.get_logger()

    # ------------------------------------------------------------ the recorder's two calls
    def add_topic(self, name: str, type_str: str, offers) -> None:
        """A topic the recorder records: advertise it (unless its type has no definition)."""
        try:
            message_class(type_str)
            full_definition(type_str)
        except (DefinitionNotFoundError, ValueError, OSError) as exc:
            self.get_logger().warning(f'skipped {name} ({type_str}): not installed here ({exc})')
            return
        self.types[name] = (type_str, latched(offers))
        self._advertise(name)

    def message(self, topic: str, data: bytes) -> None:
        """One recorded message (the recorder's thread): to the clients on its channel."""
        if topic == CLOCK and self.sim_time:
            self.now_ns = clock_ns(data)
            if self.logs and self.server is not None:
                self.server.broadcast_time(self.now_ns)
        elif topic == PARAMETER_EVENTS and self.watched_parameters and self.server is not None:
            self._parameter_event(data)
        if topic in self.last:
            self.last[topic] = data
        log = self.logs.get(topic)
        if log is not None:
            log(data, self.now_ns if self.sim_time else time.time_ns())
            self.forwarded += 1

    # ------------------------------------------------------------------------- channels
    def _advertise(self, name: str) -> None:
        type_str, is_latched = self.types[name]
        schema = foxglove.Schema(name=type_str, encoding='ros2msg',
                                 data=full_definition(type_str).encode())
        channel = foxglove.Channel(name, schema=schema, message_encoding='cdr',
                                   context=self.fox_context)
        self.channels[name], self.clients[name] = channel, set()
        self.by_channel[channel.id()] = name
        if is_latched:
            self.last.setdefault(name, None)
        self.get_logger().info(f'advertised {name} ({type_str})')

    def scan(self) -> None:
        """Unadvertise topics whose publishers are gone; advertise them again once back."""
        for name in list(self.types):
            there = self.node.count_publishers(name) > 0
            if not there and name in self.channels:
                self._stop_forwarding(name)
                channel = self.channels.pop(name)
                self.by_channel.pop(channel.id(), None)
                channel.close()
                self.get_logger().info(f'unadvertised {name}: no publisher left')
            elif there and name not in self.channels:
                self._advertise(name)

    # ----------------------------------------------------------------- client subscriptions
    def client_subscribed(self, client: int, channel_id: int, on: bool) -> None:
        """From the SDK's thread: queued for :meth:`serve_requests`."""
        self.requests.put((on, client, channel_id))

    def serve_requests(self) -> None:
        while True:
            try:
                on, client, channel_id = self.requests.get_nowait()
            except queue.Empty:
                return
            name = self.by_channel.get(channel_id)
            if name is None:
                continue
            clients = self.clients[name]
            if on:
                clients.add(client)
                self._start_forwarding(name)
            else:
                clients.discard(client)
                if not clients:
                    self._stop_forwarding(name)

    def _start_forwarding(self, name: str) -> None:
        channel = self.channels[name]
        self.logs[name] = channel.base.log  # the SDK's own; Channel.log only adds type checks
        if name not in self.presence:
            type_str, is_latched = self.types[name]
            qos = PRESENCE
            if is_latched:
                qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                 history=HistoryPolicy.KEEP_LAST)
            self.presence[name] = self.idle.create_subscription(
                message_class(type_str), name, lambda _data: None, qos, raw=True)
        last = self.last.get(name)
        if last is not None:  # a latched topic: the new client gets its message (others again)
            channel.base.log(last, self.now_ns if self.sim_time else time.time_ns())

    def _stop_forwarding(self, name: str) -> None:
        self.clients.get(name, set()).clear()
        self.logs.pop(name, None)
        sub = self.presence.pop(name, None)
        if sub is not None:
            self.idle.destroy_subscription(sub)

    # ------------------------------------------------------------------------- parameters
    def _parameter_event(self, data: bytes) -> None:
        out = parameter_updates(deserialize_message(data, ParameterEvent),
                                self.watched_parameters)
        if out:
            self.server.publish_parameter_values(out)

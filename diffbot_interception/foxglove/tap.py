"""The live view inside bringup's composed process: the recorder's messages go to Foxglove too.

A separate bridge process costs the lockstep graph a second DDS delivery of every message
(measured by benchmarks/bench_foxglove.py: a do-nothing subscriber process on the same topics
costs as much as the whole bridge).  In the composed process the recorder already receives
every topic raw; :class:`RecorderTap` wraps its :class:`..bag.recording.Recording` so that each
topic it adds becomes a channel (the same ``ros2msg`` schema as in the bag) and each message it
records is also logged to that channel while a client subscribes, with no subscription and no
deserialization of its own.  ``/clock`` drives the protocol's time in lockstep, as in
:mod:`.bridge`; the parameters go through :class:`.params.ParameterGateway` alike.
"""
from __future__ import annotations

import time

import foxglove
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rclpy.serialization import deserialize_message
from rcl_interfaces.msg import ParameterEvent

from ..bag.msgdefs import canonical_type, full_definition
from .bridge import CLOCK, Listener, clock_ns, parameter_updates
from .cli import listening, start_server
from .params import ParameterGateway

EVENTS = '/parameter_events'
LATCHED = DurabilityPolicy.TRANSIENT_LOCAL
REPLAY_DELAY = 0.2  # [s] from a subscription to a latched topic to sending its last message


class RecorderTap:
    """Serve ``recorder``'s topics on ``args.address``/``args.port`` (``args.sim_time``: /clock
    is the time).  Starting it raises SystemExit(2) if the port cannot be opened."""

    def __init__(self, recorder, args):
        self.recorder, self.sim_time = recorder, args.sim_time
        self.fox = foxglove.Context()
        self.channels: dict[str, object] = {}  # topic -> Channel
        self.topic_of: dict[int, str] = {}  # channel id -> topic
        self.clients: dict[str, set] = {}  # topic -> ids of the clients subscribed
        self.live: dict[str, object] = {}  # topic -> the channel's log, while subscribed
        self.watched_parameters: set[str] = set()
        self.latched: dict[str, tuple | None] = {}  # latched topic -> its last (data, time)
        self.replay: dict[str, float] = {}  # latched topic -> when to send it again [s]
        self.now_ns, self.forwarded, self.server = 0, 0, None
        self.helper = Node('foxglove_live_parameters', context=recorder.context)
        self.gateway = ParameterGateway(self.helper, skip={self.helper.get_fully_qualified_name()})
        recording = recorder.recording
        self._add, self._record = recording.add_topic, recording.record
        recording.add_topic, recording.record = self.add_topic, self.record
        for name, entry in recorder._topics.items():  # those found before the tap was set
            if entry is not None:
                self._advertise(name, entry.type, entry.qos.durability == LATCHED)
        start_server(args, self, Listener(self, self.gateway), self.fox)
        print(listening(args, self.server), flush=True)

    def get_logger(self):
        return self.recorder.get_logger()

    def add_topic(self, name, type_str, offers):
        self._add(name, type_str, offers)  # raises for a type not installed: not advertised
        latched = bool(offers) and all(o.qos_profile.durability == LATCHED for o in offers)
        self._advertise(name, type_str, latched)

    def _advertise(self, name: str, type_str: str, latched: bool) -> None:
        if latched:  # sent once, long before a client may come: kept for each new one
            self.latched[name] = None
        type_name = canonical_type(type_str)
        schema = foxglove.Schema(name=type_name, encoding='ros2msg',
                                 data=full_definition(type_name).encode())
        channel = foxglove.Channel(name, schema=schema, message_encoding='cdr', context=self.fox)
        self.channels[name] = channel
        self.topic_of[channel.id()] = name

    def client_subscribed(self, client: int, channel_id: int, on: bool) -> None:
        """From the SDK's thread: ``live`` says which topics to forward (one dict store)."""
        topic = self.topic_of.get(channel_id)
        if topic is None:
            return
        clients = self.clients.setdefault(topic, set())
        (clients.add if on else clients.discard)(client)
        if on and topic in self.latched:  # once the SDK has the subscription in place
            self.replay[topic] = time.monotonic() + REPLAY_DELAY
        if clients:
            self.live[topic] = self.channels[topic].base.log
        else:
            self.live.pop(topic, None)

    def record(self, topic, data, info):
        kept = self._record(topic, data, info)
        if topic == CLOCK and self.sim_time:
            self.now_ns = clock_ns(data)
            self.server.broadcast_time(self.now_ns)
        stamp = self.now_ns if self.sim_time else info['received_timestamp']
        log = self.live.get(topic)
        if log is not None:
            log(data, stamp)
            self.forwarded += 1
        if topic in self.latched:
            self.latched[topic] = (data, stamp)
        if self.replay:
            self._replay()
        if topic == EVENTS and self.watched_parameters:
            out = parameter_updates(deserialize_message(data, ParameterEvent),
                                    self.watched_parameters)
            if out:
                self.server.publish_parameter_values(out)
        return kept

    def _replay(self) -> None:
        """Send a latched topic's last message to the clients that subscribed since."""
        now = time.monotonic()
        for topic, due in list(self.replay.items()):
            kept, log = self.latched.get(topic), self.live.get(topic)
            if now >= due:
                self.replay.pop(topic, None)
                if kept is not None and log is not None:
                    log(*kept)

    def close(self) -> None:
        """Stop serving (before the nodes go): parameter requests first, then the server."""
        self.gateway.closing.set()
        self.server.stop()
        print(f'foxglove_live: stopped; {self.forwarded} messages forwarded', flush=True)
        self.gateway.close()
        self.helper.destroy_node()

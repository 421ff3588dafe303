"""The bridge process of a composed run's live view, fed by the recorder's stream (:mod:`.tap`).

``python -m diffbot_interception.foxglove.feed --back-fd N [--port P] [--address A] [--sim-time]
[--nice N]``: started by the composed process (:mod:`.inprocess`), it reads :mod:`.tap`'s
records on stdin and serves them with the Foxglove SDK's server, as ``foxglove_live`` serves
what its own DDS readers take: each topic a channel with its ``ros2msg`` schema (the
definition rosbag2 stores), CDR payloads as recorded, a latched topic's last message to each
client that subscribes, ``/clock`` the protocol's time (``--sim-time``) and every message's log
time, parameters through the nodes' own services (:class:`.params.ParameterGateway`, in this
process's own rclpy context) and their changes from ``/parameter_events``.  It runs at a lower
CPU priority (``--nice``, default 10) and ends when its stdin ends (the composed process
closed it, or died).  It writes ``ready PORT`` (or ``error TEXT``), then ``want ids`` lines
(the topics it needs) to fd N.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time

from diffbot_interception.foxglove import cli
from diffbot_interception.foxglove.tap import ADVERTISE, HEADER, MESSAGE, UNADVERTISE

CLOCK, PARAMETER_EVENTS = '/clock', '/parameter_events'
#: the composed process's nodes of the tap (no parameters of their own)
TAP_NODES = ('/foxglove_tap', '/foxglove_tap_readers')
DRAIN = 0.3  # [s] the server keeps sending this long after the records end
POLL = 0.05  # [s] subscriptions, latched re-sends and the wanted topics are served this often


class Feed:
    """Records from the tap into the SDK's channels; the Listener's bridge object."""

    def __init__(self, context, sim_time: bool, logger):
        self.fox_context, self.sim_time, self.logger = context, sim_time, logger
        self.server = None
        self.topics: dict[int, tuple] = {}  # id -> (name, type, latched)
        self.channels: dict[int, object] = {}  # id -> foxglove.Channel
        self.by_channel: dict[int, int] = {}  # SDK channel id -> topic id
        self.clients: dict[int, set[int]] = {}
        self.last: dict[int, bytes] = {}  # latched topics: their last message
        self.resend: list[int] = []  # latched topic ids a client just subscribed to
        self.watched_parameters: set[str] = set()
        self.now_ns = self.clock_sent = 0
        self.forwarded = 0

    def get_logger(self):
        return self.logger

    # --------------------------------------------------------------------- the tap's records
    def read(self, stream) -> None:
        """Serve records from ``stream`` until it ends (the reading thread)."""
        pending = b''
        while True:
            chunk = stream.read1(1 << 20)
            if not chunk:
                return
            data = pending + chunk if pending else chunk
            at, end = 0, len(data)
            while end - at >= HEADER.size:
                kind, topic_id, size = HEADER.unpack_from(data, at)
                if end - at - HEADER.size < size:
                    break
                payload = data[at + HEADER.size:at + HEADER.size + size]
                at += HEADER.size + size
                self.take(kind, topic_id, payload)
            pending = data[at:]
            if self.sim_time and self.server is not None and self.now_ns != self.clock_sent:
                self.clock_sent = self.now_ns  # the time once per read, not per /clock
                self.server.broadcast_time(self.now_ns)

    def take(self, kind: int, topic_id: int, payload: bytes) -> None:
        if kind == MESSAGE:
            self.message(topic_id, payload)
        elif kind == ADVERTISE:
            name, type_str, is_latched = payload.decode().split('\n')
            self.topics[topic_id] = (name, type_str, is_latched == '1')
            self.advertise(topic_id)
        elif kind == UNADVERTISE:
            channel = self.channels.pop(topic_id, None)
            if channel is not None:
                self.by_channel.pop(channel.id(), None)
                self.clients.pop(topic_id, None)
                channel.close()
                self.logger.info(f'unadvertised {self.topics[topic_id][0]}: no publisher left')

    def message(self, topic_id: int, data: bytes) -> None:
        from diffbot_interception.foxglove.bridge import clock_ns, parameter_updates
        name, _, is_latched = self.topics[topic_id]
        if name == CLOCK and self.sim_time:
            self.now_ns = clock_ns(data)
        elif name == PARAMETER_EVENTS and self.watched_parameters and self.server is not None:
            from rcl_interfaces.msg import ParameterEvent
            from rclpy.serialization import deserialize_message
            out = parameter_updates(deserialize_message(data, ParameterEvent),
                                    self.watched_parameters)
            if out:
                self.server.publish_parameter_values(out)
        if is_latched:
            self.last[topic_id] = data
        channel = self.channels.get(topic_id)
        if channel is not None and self.clients.get(topic_id):
            channel.base.log(data, self.now_ns if self.sim_time else time.time_ns())
            self.forwarded += 1

    def advertise(self, topic_id: int) -> None:
        import foxglove

        from diffbot_interception.bag.msgdefs import full_definition
        name, type_str, _ = self.topics[topic_id]
        schema = foxglove.Schema(name=type_str, encoding='ros2msg',
                                 data=full_definition(type_str).encode())
        channel = foxglove.Channel(name, schema=schema, message_encoding='cdr',
                                   context=self.fox_context)
        self.channels[topic_id], self.clients[topic_id] = channel, set()
        self.by_channel[channel.id()] = topic_id
        self.logger.info(f'advertised {name} ({type_str})')

    # ------------------------------------------------------------------ client subscriptions
    def client_subscribed(self, client: int, channel_id: int, on: bool) -> None:
        """From the SDK's thread."""
        topic_id = self.by_channel.get(channel_id)
        clients = self.clients.get(topic_id)
        if clients is None:
            return
        if on:
            clients.add(client)
            if self.topics[topic_id][2]:
                self.resend.append(topic_id)
        else:
            clients.discard(client)

    def serve_resends(self) -> None:
        """A latched topic's last message to the client that just subscribed (others again)."""
        while self.resend:
            topic_id = self.resend.pop()
            data, channel = self.last.get(topic_id), self.channels.get(topic_id)
            if data is not None and channel is not None:
                channel.base.log(data, self.now_ns if self.sim_time else time.time_ns())

    def wanted(self) -> set[int]:
        """The topic ids the tap must send: subscribed ones, /clock for the time while any
        is, /parameter_events while parameters are watched (latched ones it sends anyway)."""
        ids = {i for i, c in list(self.clients.items()) if c}
        names = {self.topics[i][0]: i for i in list(self.topics)}
        if ids and self.sim_time and CLOCK in names:
            ids.add(names[CLOCK])
        if self.watched_parameters and PARAMETER_EVENTS in names:
            ids.add(names[PARAMETER_EVENTS])
        return ids


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='feed', description=__doc__.split('\n\n')[0])
    p.add_argument('--back-fd', type=int, required=True, help='where to write ready / want')
    p.add_argument('--port', type=int, default=cli.DEFAULT_PORT)
    p.add_argument('--address', default=cli.DEFAULT_ADDRESS)
    p.add_argument('--sim-time', action='store_true')
    p.add_argument('--nice', type=int, default=cli.DEFAULT_NICE)
    return p


def serve(back, feed, stop) -> None:
    """Poll loop of the main thread: latched re-sends and the wanted topics, until ``stop``."""
    sent = None
    while not stop.wait(POLL):
        feed.serve_resends()
        ids = feed.wanted()
        if ids != sent:
            sent = ids
            back.write(f'want {",".join(map(str, sorted(ids)))}\n')
            back.flush()


def run(args, back, feed, gateway, server, stop) -> None:
    """Serve the records on stdin until it ends or a signal; then stop the server."""
    back.write(f'ready {server.port}\n')
    print(cli.listening(args, server), flush=True)
    reader = threading.Thread(target=lambda: (feed.read(sys.stdin.buffer), stop.set()),
                              daemon=True)
    reader.start()
    cpu0 = time.process_time()
    try:
        serve(back, feed, stop)
    except BrokenPipeError:
        pass  # the composed process is gone
    finally:
        gateway.closing.set()
        time.sleep(DRAIN)  # the SDK sends on its own threads: the run's last messages too
        server.stop()
        print(f'{cli.PROG}: stopped; {feed.forwarded} messages forwarded, '
              f'{time.process_time() - cpu0:.2f} s CPU since listening (a composed run\'s '
              'bridge, fed by its recorder)', flush=True)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from diffbot_interception.nodes.lifeline import set_parent_death_signal
    set_parent_death_signal()  # the composed process's death ends it too (and stdin's end)
    if args.nice:
        os.nice(args.nice)
    import foxglove
    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    from diffbot_interception.foxglove.bridge import Listener
    from diffbot_interception.foxglove.params import ParameterGateway
    from diffbot_interception.nodes.process import apply_discovery_defaults
    back = os.fdopen(args.back_fd, 'w', buffering=1)
    apply_discovery_defaults()
    rclpy.init(args=['feed'], signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda _s, _f: stop.set())
    helper = Node(f'{cli.PROG}_parameters')
    gateway = ParameterGateway(helper, skip={helper.get_fully_qualified_name(), *TAP_NODES})
    feed = Feed(foxglove.Context(), args.sim_time, helper.get_logger())
    try:
        server = cli.start_server(args, feed, Listener(feed, gateway), feed.fox_context)
    except SystemExit:  # start_server said why on stderr
        back.write('error cannot listen\n')
        return 2
    else:
        run(args, back, feed, gateway, server, stop)
        return 0
    finally:
        gateway.close()
        helper.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())

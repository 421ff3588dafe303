"""The composed process's side of the live view: the recorder's stream, down a pipe.

``bringup --foxglove`` on a composed graph that records every topic (the default in
simulation) does not give the bridge process DDS readers of its own: the recorder already
takes every topic's CDR bytes (:class:`..bag.recording.Recording`), and each message it records
is handed to :meth:`Tap.message`, which queues it; the queue goes down the bridge's pipe in
one write every 50 ms or :data:`FLUSH_COUNT` messages.  Only the topics the bridge asks
for are sent (those a Foxglove client subscribes to, ``/clock`` for the time, ``/parameter_events``
while parameters are watched, latched topics always), so that with no client the tap costs a
set lookup per message.  The pipe is non-blocking: a bridge that falls behind loses messages
(counted), the graph never waits for it.  The bridge process is :mod:`.feed`.

Records on the pipe: a header ``<BHI`` (kind, topic id, payload length), then the payload:
:data:`ADVERTISE` ``name\\ntype\\nlatched`` (UTF-8), :data:`MESSAGE` the CDR bytes,
:data:`UNADVERTISE` nothing.  The bridge answers on its own pipe with lines: ``ready PORT``
(or ``error TEXT``) once, then the wanted topic ids, ``want 1,4,7``, whenever they change.

The first time the bridge wants a topic, the tap holds a DDS reader on it on a node no
executor spins, until the topic's next message: it only counts, so that the plant's start gate
(``ros.wait_for_subscribers``) sees the view as it saw the bridge process's readers; past the
gate it would cost every message one more delivery (about 4 % of a lockstep step).
"""
from __future__ import annotations

import fcntl
import os
import struct
import threading

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from diffbot_interception.bag.msgdefs import DefinitionNotFoundError, full_definition, message_class

HEADER = struct.Struct('<BHI')
ADVERTISE, MESSAGE, UNADVERTISE = 1, 2, 3
FLUSH_COUNT = 512  # queued messages go down the pipe once there are this many, or once the
#                    composed process's timer (every 50 ms, inprocess.SERVE_PERIOD) says so
PIPE_SIZE = 1 << 20  # [bytes] asked of the kernel for the pipe (F_SETPIPE_SZ)
BACKLOG = 1 << 22  # [bytes] at most this much waits for the pipe; newer messages are dropped
SCAN_PERIOD = 1.0  # [s] topics without publishers are looked for this often
F_SETPIPE_SZ = 1031  # <linux/fcntl.h>
#: the placeholder readers: one message kept, never taken
PRESENCE = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                      history=HistoryPolicy.KEEP_LAST)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)


def latched(offers) -> bool:
    return bool(offers) and all(o.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                for o in offers)


def record(kind: int, topic_id: int, payload: bytes = b'') -> bytes:
    return HEADER.pack(kind, topic_id, len(payload)) + payload


class Tap:
    """Recorded messages into the pipe ``fd`` (see the module docstring); ``node`` (spun by
    the composed executor) holds the timer, ``idle`` (never spun) the placeholder readers."""

    def __init__(self, fd: int, node, idle):
        self.fd, self.node, self.idle = fd, node, idle
        os.set_blocking(fd, False)
        try:
            fcntl.fcntl(fd, F_SETPIPE_SZ, PIPE_SIZE)
        except OSError:
            pass  # the default 64 KiB: more is dropped on a slow bridge, nothing else
        self.ids: dict[str, int] = {}
        self.types: dict[str, tuple[str, bool]] = {}  # topic -> (type, latched)
        self.advertised: set[str] = set()
        self.missing: set[str] = set()  # advertised topics without a publisher at the last scan
        self.wanted: set[str] = set()  # the bridge asks for these (latched ones: always)
        self.presence: dict[str, object] = {}
        self.held: set[str] = set()  # topics that have had a placeholder reader
        self.heard: set[str] = set()  # topics sent since their reader was made
        self.prefix: dict[str, bytes] = {}  # topic -> its records' kind and id
        self.pending: list = []  # (topic, data) queued; (None, record) for the others
        self.flush_due = False  # set by the timer: the next message writes the queue
        self.buffer, self.lock = bytearray(), threading.Lock()  # bytes for the pipe
        self.sent = self.dropped = 0

    # ------------------------------------------------------------ the recorder's two calls
    def add_topic(self, name: str, type_str: str, offers) -> None:
        """A topic the recorder records: advertise it (unless its type has no definition)."""
        try:
            message_class(type_str)
            full_definition(type_str)
        except (DefinitionNotFoundError, ValueError, OSError) as exc:
            self.node.get_logger().warning(f'skipped {name} ({type_str}): not installed here '
                                           f'({exc})')
            return
        self.ids.setdefault(name, len(self.ids))
        self.prefix[name] = HEADER.pack(MESSAGE, self.ids[name], 0)[:3]
        self.types[name] = (type_str, latched(offers))
        self._advertise(name)

    def message(self, topic: str, data: bytes) -> None:
        """One recorded message (the recorder's thread): queued if wanted, the queue
        written once it holds FLUSH_COUNT messages or the timer said it is due."""
        if topic not in self.wanted:
            if self.flush_due:
                self.flush()
            return
        with self.lock:
            pending = self.pending
            pending.append((topic, data))
        if len(pending) >= FLUSH_COUNT or self.flush_due:
            self.flush()

    # ------------------------------------------------------------------------- the pipe
    def flush(self) -> None:
        """Write the queue (messages and, in their order, the advertisements) to the pipe."""
        with self.lock:
            pending, self.pending, self.flush_due = self.pending, [], False
            if self.presence:
                self.heard.update(t for t, _ in pending if t in self.presence)
            if len(self.buffer) > BACKLOG:  # the bridge is far behind: messages are dropped
                kept = [(t, d) for t, d in pending if t is None]
                self.dropped += len(pending) - len(kept)
                pending = kept
            prefix, parts = self.prefix, []
            for topic, data in pending:
                if topic is None:  # a record of its own (advertise, unadvertise)
                    parts.append(data)
                else:
                    parts += (prefix[topic], len(data).to_bytes(4, 'little'), data)
                    self.sent += 1
            self.buffer += b''.join(parts)
            self._write()

    def _write(self) -> None:
        if not self.buffer:
            return
        try:
            n = os.write(self.fd, self.buffer)
        except BlockingIOError:
            return  # the bridge is behind: the buffer waits (up to BACKLOG)
        except OSError:  # the bridge is gone (EPIPE): nothing more is sent
            self.wanted = set()
            self.buffer.clear()
            return
        del self.buffer[:n]

    def _send(self, data: bytes) -> None:
        """Queue a record behind the messages queued so far (written with the next flush)."""
        with self.lock:
            self.pending.append((None, data))
        self.flush_due = True

    def _advertise(self, name: str) -> None:
        type_str, is_latched = self.types[name]
        self.advertised.add(name)
        if is_latched:
            self.wanted = self.wanted | {name}
        self._send(record(ADVERTISE, self.ids[name], f'{name}\n{type_str}\n{int(is_latched)}'
                          .encode()))

    def scan(self) -> None:
        """Unadvertise topics without publishers at two scans in a row (not at a run's end,
        while the recorder still drains what they sent); advertise them again once back."""
        for name in list(self.types):
            there = self.node.count_publishers(name) > 0
            if there:
                self.missing.discard(name)
            if not there and name in self.advertised:
                if name in self.missing:
                    self.advertised.discard(name)
                    self._send(record(UNADVERTISE, self.ids[name]))
                self.missing.add(name)
            elif there and name not in self.advertised:
                self._advertise(name)

    # ----------------------------------------------------------------- what the bridge wants
    def want(self, ids) -> None:
        """The bridge's ``want`` line: the topics to send from now on (and hold readers on)."""
        names = {n for n, i in list(self.ids.items()) if i in ids}  # list(): atomic
        names |= {n for n, (_, is_latched) in list(self.types.items()) if is_latched}
        self.wanted = names
        for name in sorted(names - self.held):  # once per topic: for the start gate
            self.held.add(name)
            type_str, is_latched = self.types[name]
            self.presence[name] = self.idle.create_subscription(
                message_class(type_str), name, lambda _data: None,
                LATCHED if is_latched else PRESENCE, raw=True)

    def retire_readers(self) -> None:
        """Remove the placeholder readers of topics that have had a message since: the
        graph is past its start gate there (each reader costs every message a delivery)."""
        for name in [n for n in self.presence if n in self.heard]:
            self.idle.destroy_subscription(self.presence.pop(name))

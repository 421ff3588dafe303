"""The one way to read decoded messages out of a bag.

:func:`iter_decoded` yields each message of a bag decoded: as a read-only CDR view
(:mod:`.cdr`, a tenth of rclpy's cost: whole seconds on a long bag) where the type has
one, else as rclpy's message object.  The views have rclpy's attribute paths, so a reader
does not care which it got.  Raw bytes (replay, repair) come from
:func:`diffbot_interception.bag.reader.iter_raw`.
"""
from __future__ import annotations

from typing import Iterator, NamedTuple

from rclpy.serialization import deserialize_message

from diffbot_interception.bag import msgdefs
from diffbot_interception.bag.reader import iter_raw
from diffbot_interception.wire import cdr


class Decoded(NamedTuple):
    """One message of a bag: its topic, the decoded message and its times [ns]."""

    topic: str
    msg: object
    log_time_ns: int
    publish_time_ns: int


def deserialize(type_str: str, data: bytes):
    """rclpy's message object of the CDR bytes of a ``pkg/msg/Type`` message."""
    return deserialize_message(data, msgdefs.message_class(type_str))


def decoder_of(type_str: str):
    """``decode(data)`` for messages of ``type_str``: a CDR view where one exists."""
    if type_str in cdr.DECODERS:
        return cdr.decoder(msgdefs.message_class(type_str))
    return lambda data: deserialize(type_str, data)


def iter_decoded(bag, topics=None, log_time_order: bool = True) -> Iterator[Decoded]:
    """The messages of ``bag`` (directory or .mcap file) on ``topics`` (all if None),
    decoded, in log-time order (see :func:`~diffbot_interception.bag.reader.iter_raw`)."""
    decoders = {}
    for raw in iter_raw(bag, topics, log_time_order):
        decode = decoders.get(raw.type)
        if decode is None:
            decode = decoders[raw.type] = decoder_of(raw.type)
        yield Decoded(raw.topic, decode(raw.data), raw.log_time_ns, raw.publish_time_ns)

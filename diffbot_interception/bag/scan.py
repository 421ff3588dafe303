"""Read an MCAP file record by record, without its summary (files cut short by a crash).

:func:`scan_records` walks the records from the start, never seeking, and stops at
the first record that is cut short or corrupt; :func:`has_summary` and
:func:`is_sealed` tell how a file was ended.
"""
import io
import struct

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import MCAP0_MAGIC


class BagError(ValueError):
    """A path that is not a readable bag (message names the path)."""


class ScanState:
    """What :func:`scan_records` found: counts, where and why it stopped."""

    def __init__(self):
        self.chunks = 0
        self.data_end = False
        self.valid_bytes = 0
        self.stop_reason = ''


_TOP_LEVEL = (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE)


def _parse(opcode, body):
    """Parse an un-chunked schema, channel or message body."""
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    return Schema.read(stream) if opcode == Opcode.SCHEMA else Channel.read(stream)


def scan_records(stream, state):
    """Yield the schema, channel and message records of an MCAP stream in file order.

    Reads record by record without seeking and stops, without raising, at the first
    record that is cut short or corrupt (a chunk counts only when it decompresses
    and its CRC matches), or at the data-end record.

    Parameters
    ----------
    stream : binary file
        Positioned at the start of the file.
    state : ScanState
        Filled in: complete chunks, ``data_end``, ``valid_bytes`` (length of the
        intact prefix [bytes]) and ``stop_reason``.

    Yields
    ------
    mcap.records.Schema or Channel or Message
    """
    if stream.read(8) != MCAP0_MAGIC:
        raise BagError('not an MCAP file (bad magic)')
    state.valid_bytes = 8
    while True:
        head = stream.read(9)
        if len(head) < 9:
            state.stop_reason = 'end of data' if not head else 'truncated record header'
            return
        opcode, length = struct.unpack('<BQ', head)
        body = stream.read(length) if length < 2**32 else b''
        if len(body) < length:
            state.stop_reason = f'record (opcode 0x{opcode:02x}) cut short'
            return
        try:
            if opcode == Opcode.CHUNK:
                records = breakup_chunk(Chunk.read(ReadDataStream(io.BytesIO(body))),
                                        validate_crc=True)
            elif opcode in _TOP_LEVEL:
                records = [_parse(opcode, body)]
            else:
                records = []
        except Exception as exc:  # noqa: BLE001  (any decoding failure ends the scan)
            state.stop_reason = f'corrupt record (opcode 0x{opcode:02x}): {exc}'
            return
        state.valid_bytes += 9 + length
        state.chunks += opcode == Opcode.CHUNK
        yield from (r for r in records if isinstance(r, (Schema, Channel, Message)))
        if opcode in (Opcode.DATA_END, Opcode.FOOTER):
            state.data_end = True
            state.stop_reason = 'data end'
            return


def has_summary(file_name):
    """Tell whether an MCAP file is finished (footer, summary with chunk indexes)."""
    try:
        with open(file_name, 'rb') as stream:
            summary = make_reader(stream).get_summary()
    except (McapError, ValueError, OSError, EOFError, struct.error):
        return False
    return summary is not None and bool(summary.chunk_indexes)


def is_sealed(file_name):
    """Tell whether an MCAP file ends with a footer record and the magic (maybe no summary)."""
    tail = 1 + 8 + 20 + len(MCAP0_MAGIC)  # footer record, magic
    try:
        with open(file_name, 'rb') as stream:
            if stream.seek(0, io.SEEK_END) < len(MCAP0_MAGIC) + tail:
                return False
            stream.seek(-tail, io.SEEK_END)
            data = stream.read(tail)
    except OSError:
        return False
    return (data[0] == Opcode.FOOTER and struct.unpack('<Q', data[1:9])[0] == 20
            and data[-len(MCAP0_MAGIC):] == MCAP0_MAGIC)

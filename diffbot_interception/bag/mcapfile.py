"""One MCAP file of a bag, written through an unbuffered file that never ends mid-record.

:class:`DirectFile` hands every write to the OS before returning (so a SIGKILL loses
only what the MCAP writer has not written yet) and, when a write fails (full disk),
truncates the file to where that write started: the file then always ends at a whole
record. :func:`seal_bytes` is what ends such a file as a valid MCAP without a summary.
:class:`McapFile` is one file of a bag (:class:`.writer.BagWriter` splits a bag into
several): its schemas and channels, its messages and their time span, its size, and
how it ends (finished with a summary, or sealed after an error).
"""
import os

from mcap.data_stream import RecordBuilder
from mcap.records import DataEnd, Footer
from mcap.writer import LIBRARY_IDENTIFIER, MCAP0_MAGIC, Writer

from diffbot_interception.bag.metadata import file_stats

LIBRARY = f'diffbot_interception rosbag2-mcap writer; {LIBRARY_IDENTIFIER}'
#: Bytes of a message record besides its data (opcode, length, channel, sequence, times).
MESSAGE_OVERHEAD = 31


def seal_bytes():
    """Return the end of an MCAP file without a summary: DataEnd, Footer and magic [50 bytes]."""
    builder = RecordBuilder()
    DataEnd(data_section_crc=0).write(builder)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(builder)
    return builder.end() + MCAP0_MAGIC


class DirectFile:
    """Write-through binary file: each ``write`` reaches the OS before it returns.

    A write that fails is cut back (``ftruncate``) to where it started, so the file
    always ends at a whole record of the MCAP writer.
    """

    def __init__(self, path, fsync=False):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0
        self._fsync = fsync

    def write(self, data):
        view, start = memoryview(data), self._pos
        try:
            while view:
                written = os.write(self._fd, view)
                self._pos += written
                view = view[written:]
            if self._fsync and data:
                os.fsync(self._fd)
        except OSError:
            self.cut(start)
            raise
        return len(data)

    def cut(self, pos):
        """Drop everything from byte ``pos`` on (best effort: errors are ignored)."""
        try:
            os.ftruncate(self._fd, pos)
            os.lseek(self._fd, pos, os.SEEK_SET)
            self._pos = pos
        except OSError:
            pass

    def tell(self):
        return self._pos

    def flush(self):
        pass

    def close(self):
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


class McapFile:
    """One MCAP file (profile ``ros2``) of a bag.

    Parameters
    ----------
    path : str
        File to create (it must not exist).
    compression : mcap.writer.CompressionType
        Chunk compression.
    chunk_size : int
        Uncompressed size at which a chunk is finished and written [bytes].
    fsync : bool
        ``os.fsync`` after every chunk.

    Attributes
    ----------
    stats : dict
        :func:`.metadata.file_stats` of the file, kept up to date.
    """

    def __init__(self, path, compression, chunk_size, fsync=False):
        self.stream = DirectFile(path, fsync)
        try:
            self._mcap = Writer(self.stream, chunk_size=chunk_size, compression=compression)
            self._mcap.start(profile='ros2', library=LIBRARY)
        except BaseException:  # no header (full disk): leave no file that is not MCAP
            self.stream.close()
            os.remove(path)
            raise
        self._schemas, self._channels, self._pending = {}, {}, 0
        self.stats = file_stats(os.path.basename(path))

    def register(self, info):
        """Add a topic's schema (once per type) and channel; ``info`` as BagWriter keeps it."""
        type_str = info['type']
        if type_str not in self._schemas:
            self._schemas[type_str] = self._mcap.register_schema(
                name=type_str, encoding='ros2msg', data=info['definition'].encode('utf-8'))
        self._channels[info['name']] = self._mcap.register_channel(
            topic=info['name'], message_encoding='cdr', schema_id=self._schemas[type_str],
            metadata={'offered_qos_profiles': info['offered_qos_profiles'],
                      'topic_type_hash': info['type_description_hash']})

    def add(self, topic, data, log_time_ns, publish_time_ns, sequence):
        """Append one message of a registered topic (times [ns]); raises OSError."""
        before = self.stream.tell()
        self._mcap.add_message(channel_id=self._channels[topic], log_time=log_time_ns,
                               data=data, publish_time=publish_time_ns, sequence=sequence)
        stats = self.stats
        stats['message_count'] += 1
        if stats['start_ns'] is None:
            stats['start_ns'] = stats['end_ns'] = log_time_ns
        stats['start_ns'] = min(stats['start_ns'], log_time_ns)
        stats['end_ns'] = max(stats['end_ns'], log_time_ns)
        moved = self.stream.tell() != before  # a chunk went out, this message in it
        self._pending = 0 if moved else self._pending + len(data) + MESSAGE_OVERHEAD

    @property
    def written(self):
        """Return the bytes handed to the OS [bytes]."""
        return self.stream.tell()

    @property
    def size(self):
        """Return the file's size with the open chunk counted uncompressed [bytes]."""
        return self.stream.tell() + self._pending

    def flush(self):
        """Finish the open chunk and hand it to the OS."""
        self._mcap.flush()
        self._pending = 0

    def finish(self, metadata_text):
        """Write the ``rosbag2`` metadata record, the summary and the footer; close.

        If that fails, the file is cut back to before the attempt and sealed, and the
        error is raised.
        """
        mark = self.stream.tell()
        try:
            self._mcap.add_metadata('rosbag2', {'serialized_metadata': metadata_text})
            self._mcap.finish()
        except BaseException:
            self.stream.cut(mark)
            self.seal()
            raise
        self.stream.close()

    def seal(self):
        """End the file with a footer and no summary (after an error); close it."""
        try:
            self.stream.write(seal_bytes())
        except OSError:
            pass  # cut back to the last record: still repairable
        self.stream.close()

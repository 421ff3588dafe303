"""Write rosbag2 bag directories with MCAP storage, as rosbag2 Jazzy does.

A bag is a directory holding ``bag_0.mcap`` (``bag_1.mcap``, ... when split) and
``metadata.yaml`` (:mod:`.metadata`). Each MCAP file has profile ``ros2``; one schema
per type (encoding ``ros2msg``, the full definition text of :mod:`.msgdefs`); one
channel per topic (message encoding ``cdr``, metadata ``offered_qos_profiles`` as a
YAML string and ``topic_type_hash``); messages with log time = receive time and
publish time = the sender's stamp; chunked and compressed (``zstd`` by default,
``lz4`` or ``none``). When a file is finished, the bag metadata is also stored in it
as a metadata record named ``rosbag2``, as rosbag2 does.

Splitting, as rosbag2's ``--max-bag-size`` / ``--max-bag-duration``: before a message
is written, the open file is finished (summary, footer: a complete MCAP of its own)
and the next one opened with every schema and channel again, when the file's size
has reached ``max_file_size`` or the message's log time is more than
``max_file_duration`` after the file's first message. The size counts the bytes
written plus the open chunk uncompressed, so a file never ends above the limit by
more than one message and its summary. ``metadata.yaml`` is written on close (the
reader finds the files of a bag without it).

Rotation (a standing session that runs for days): with ``max_files`` > 0, once a split
leaves more than ``max_files`` files, the oldest are deleted first; the bag's size and
metadata (files, message counts) then count the files kept, so ``max_total_size`` caps
what is kept, not what was ever written.  File names keep counting up (``bag_7.mcap``...).

Crash safety: every finished chunk goes to the operating system in one ``os.write``
as soon as it fills (no user-space buffering), so a SIGKILL loses at most the chunk
being filled, i.e. ``chunk_size`` bytes of uncompressed messages; call
:meth:`BagWriter.flush` periodically to also bound the loss in time. ``fsync=True``
also survives power loss, at a cost per chunk. A write that fails (full disk) is cut
back to the last whole record, and :meth:`BagWriter.abort` then ends the file with a
footer (50 bytes), so every MCAP reader opens it; :func:`.repair.repair_bag` rebuilds
the summary and ``metadata.yaml``.
"""
import os

from mcap.writer import CompressionType
from rclpy.serialization import serialize_message

from diffbot_interception.bag import msgdefs
from diffbot_interception.bag.mcapfile import McapFile
from diffbot_interception.bag.metadata import build_metadata, metadata_yaml, offered_profiles, write_metadata
from diffbot_interception.bag.qos import default_qos_yaml

#: Default uncompressed chunk size [bytes]: ~85 Odometry messages, so a SIGKILL loses
#: under 0.1 s of a 1 kHz topic while zstd still compresses well.
DEFAULT_CHUNK_SIZE = 64 * 1024
COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}
BAG_FILE_NAME = 'bag_0.mcap'
#: Name of the i-th file of a split bag.
SPLIT_FILE_NAME = 'bag_{}.mcap'


class BagWriter:
    """Write a rosbag2 bag directory (MCAP storage); see the module docstring.

    Parameters
    ----------
    path : str
        Bag directory; created if missing. It must not hold ``file_name`` already.
    compression : {'zstd', 'lz4', 'none'}
        Chunk compression.
    chunk_size : int
        Uncompressed size at which a chunk is finished and written [bytes].
    fsync : bool
        ``os.fsync`` after every chunk (power-loss safety).
    file_name : str
        Name of the first MCAP file inside ``path`` (later ones: ``bag_<i>.mcap``).
    max_file_size : int
        Split when the open file reaches this size [bytes]; 0: never.
    max_file_duration : float
        Split when a message is logged more than this after the file's first [s]; 0: never.
    write_metadata_file : bool
        Write ``metadata.yaml`` on close.

    Raises
    ------
    OSError
        If the directory or file cannot be created (``FileExistsError`` if the file
        exists).
    ValueError
        On an unknown compression, a chunk size below 1 byte or a negative limit.
    """

    def __init__(self, path, compression='zstd', chunk_size=DEFAULT_CHUNK_SIZE,
                 fsync=False, file_name=BAG_FILE_NAME, *, max_file_size=0,
                 max_file_duration=0.0, write_metadata_file=True, max_files=0):
        if compression not in COMPRESSIONS:
            raise ValueError(f'compression must be one of {sorted(COMPRESSIONS)}, '
                             f'not {compression!r}')
        if int(chunk_size) < 1:
            raise ValueError(f'chunk_size must be >= 1 byte, not {chunk_size}')
        if max_file_size < 0 or max_file_duration < 0 or max_files < 0:
            raise ValueError('max_file_size, max_file_duration and max_files must be >= 0')
        self.path = os.fspath(path)
        self._options = (COMPRESSIONS[compression], int(chunk_size), fsync)
        self.max_file_size = int(max_file_size)
        self._max_duration_ns = int(round(max_file_duration * 1e9))
        self._write_metadata = write_metadata_file
        self._topics, self._files, self._done_bytes = {}, [], 0
        self.max_files, self._opened, self._file_counts = int(max_files), 0, []
        self.deleted_files = []   #: names of the files rotation deleted, oldest first
        self.closed = False
        os.makedirs(self.path, exist_ok=True)
        self._open(file_name)

    def _open(self, file_name):
        """Start the MCAP file ``file_name`` and register every known topic in it."""
        self.file_name = file_name
        self.mcap_path = os.path.join(self.path, file_name)
        self._file = McapFile(self.mcap_path, *self._options)
        self._files.append(self._file.stats)
        self._file_counts.append({})
        self._opened += 1
        for info in self._topics.values():
            self._file.register(info)

    def add_topic(self, name, type_str, qos_profiles_yaml=None, *, type_hash=None,
                  definition=None):
        """Register a topic (schema and channel); a second call for it is ignored.

        Parameters
        ----------
        name : str
            Topic name.
        type_str : str
            ``pkg/msg/Type``.
        qos_profiles_yaml : str, optional
            Offered QoS profiles (:func:`.qos.qos_profiles_yaml`); default
            :func:`.qos.default_qos_yaml`.
        type_hash : str, optional
            RIHS01 hash; default from the installed type description.
        definition : str, optional
            Schema text; default :func:`.msgdefs.full_definition` (give it to copy a
            schema from another bag).
        """
        if name in self._topics:
            return
        type_str = msgdefs.canonical_type(type_str)
        qos = default_qos_yaml() if qos_profiles_yaml is None else qos_profiles_yaml
        info = {'name': name, 'type': type_str, 'offered_qos_profiles': qos,
                'offers': offered_profiles(qos),  # parsed once, for every metadata()
                'type_description_hash': msgdefs.type_hash(type_str) if type_hash is None
                else type_hash,
                'message_count': 0, 'deleted': 0,
                'definition': msgdefs.full_definition(type_str) if definition is None
                else definition}
        self._file.register(info)
        self._topics[name] = info

    def write(self, topic, data, log_time_ns, publish_time_ns=None, sequence=None):
        """Append one serialized (CDR) message of a registered topic (splitting first if due).

        Parameters
        ----------
        topic : str
            A topic given to :meth:`add_topic`.
        data : bytes
            CDR bytes (``serialize_message`` or a raw subscription).
        log_time_ns : int
            Receive time [ns since the epoch].
        publish_time_ns : int, optional
            Sender's time stamp [ns]; default ``log_time_ns``.
        sequence : int, optional
            Message sequence number; default the topic's own count, from 1.

        Raises
        ------
        KeyError
            For a topic never added.
        OSError
            If the file cannot be written (disk full, ...).
        """
        info = self._topics[topic]
        log_time_ns = int(log_time_ns)
        if self._split_due(log_time_ns):
            self._split()
        self._file.add(topic, bytes(data), log_time_ns,
                       int(log_time_ns if publish_time_ns is None else publish_time_ns),
                       info['message_count'] + 1 if sequence is None else int(sequence))
        info['message_count'] += 1
        counts = self._file_counts[-1]
        counts[topic] = counts.get(topic, 0) + 1

    def write_msg(self, topic, msg, log_time_ns, publish_time_ns=None, sequence=None):
        """Serialize a message object and :meth:`write` it (adds the topic if new)."""
        if topic not in self._topics:
            cls = type(msg)
            pkg = cls.__module__.split('.')[0]
            self.add_topic(topic, f'{pkg}/msg/{cls.__name__}')
        self.write(topic, serialize_message(msg), log_time_ns, publish_time_ns, sequence)

    def _split_due(self, log_time_ns):
        current = self._file.stats
        if current['message_count'] == 0:
            return False
        if self.max_file_size and self._file.size >= self.max_file_size:
            return True
        return bool(self._max_duration_ns) and \
            log_time_ns - current['start_ns'] > self._max_duration_ns

    def _split(self):
        """Finish the open file and open the next one (``bag_<i>.mcap``)."""
        self._finish_or_seal()
        try:
            self._open(SPLIT_FILE_NAME.format(self._opened))
        except BaseException:
            self.closed = True  # nothing is open any more
            raise
        while self.max_files and len(self._files) > self.max_files:
            self._delete_oldest()

    def _delete_oldest(self):
        """Rotation: delete the oldest finished file; size and metadata forget it."""
        stats, counts = self._files.pop(0), self._file_counts.pop(0)
        path = os.path.join(self.path, stats['path'])
        try:
            self._done_bytes -= os.path.getsize(path)
            os.remove(path)
        except FileNotFoundError:
            pass
        for topic, n in counts.items():
            self._topics[topic]['deleted'] += n
        self.deleted_files.append(stats['path'])

    def _finish_or_seal(self):
        """Finish the open file (see :meth:`.mcapfile.McapFile.finish`)."""
        meta = self.metadata()['rosbag2_bagfile_information']
        try:
            self._file.finish(metadata_yaml(meta, fast=True))
        except BaseException:
            self.closed = True
            raise
        self._done_bytes += self._file.written

    @property
    def counts(self):
        """Return the messages written per topic, ``{topic: count}``."""
        return {name: t['message_count'] for name, t in self._topics.items()}

    @property
    def topics(self):
        """Return the registered topics, ``{topic: type}``."""
        return {name: t['type'] for name, t in self._topics.items()}

    @property
    def files(self):
        """Return the file names of the bag so far, in recording order."""
        return [f['path'] for f in self._files]

    @property
    def bytes_written(self):
        """Return the bytes of the bag handed to the OS so far [bytes]."""
        return self._done_bytes + self._file.written

    @property
    def size(self):
        """Return the bag's size so far, the open chunk counted uncompressed [bytes]."""
        return self._done_bytes + self._file.size

    def flush(self):
        """Finish the chunk being filled and hand it to the OS (bounds crash loss in time)."""
        self._file.flush()

    def metadata(self):
        """Return the ``metadata.yaml`` mapping of what has been written so far."""
        topics = [dict(t, offered_qos_profiles=t['offers'],
                       message_count=t['message_count'] - t['deleted'])
                  for t in self._topics.values()]
        return build_metadata(self._files, topics)

    def close(self):
        """Finish the open file and write ``metadata.yaml``; idempotent.

        If finishing fails (disk full), the file is cut back to before the attempt and
        ended with a footer, as :meth:`abort` does, and the error is raised.
        """
        if self.closed:
            return
        self._finish_or_seal()
        self.closed = True
        if self._write_metadata:
            write_metadata(self.path, self.metadata())

    def abort(self):
        """Stop after a write error: end the file with a footer (no summary) and close it.

        The messages of the chunk being filled are lost; the file opens in any MCAP
        reader, and :func:`.repair.repair_bag` gives it a summary and ``metadata.yaml``.
        """
        if not self.closed:
            self.closed = True
            self._file.seal()

    def __enter__(self):  # noqa: D105
        return self

    def __exit__(self, *exc):  # noqa: D105
        self.close()
        return False

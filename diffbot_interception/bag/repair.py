"""Rebuild a finished bag from MCAP files cut short (``diffbot bag-repair BAG``).

A recorder killed with SIGKILL (or stopped by a full disk) leaves its last file
without a summary (or with a footer but no summary) and no up-to-date
``metadata.yaml``. Every chunk written before is intact on disk (:mod:`.writer`
hands each to the OS as it is finished), so :func:`repair_bag` reads each such file
record by record (:func:`.scan.scan_records`) and keeps every complete chunk and
message; the files of a split bag that are finished are left alone. A file is
repaired in one of two ways:

- rewritten (the default): the original is moved aside as ``<file>.orig`` and a
  finished file with the same schemas, channels (QoS metadata included), messages
  and a full summary takes its place;
- sealed in place, when the filesystem has no room for a copy (or the copy runs
  out of space): the cut tail is truncated and a footer appended (50 bytes), which
  every MCAP reader opens (they read such a file without its index).

Then ``metadata.yaml`` is rebuilt from the files, listing every file of the bag. A
space reserve a killed recorder left (:mod:`.space`) is removed first.
"""
import argparse
import errno
import os
import sys
from dataclasses import dataclass, field

from mcap.records import Channel, Message, Schema
from mcap.writer import MCAP0_MAGIC

from diffbot_interception.bag.mcapfile import seal_bytes
from diffbot_interception.bag.metadata import build_metadata, file_stats, write_metadata
from diffbot_interception.bag.reader import iter_raw, mcap_files, read_metadata, topic_info
from diffbot_interception.bag.scan import BagError, ScanState, has_summary, is_sealed, scan_records
from diffbot_interception.bag.space import free_bytes, remove_leftover_reserve
from diffbot_interception.bag.writer import DEFAULT_CHUNK_SIZE, BagWriter

BACKUP_SUFFIX = '.orig'
#: Room a rewrite needs beyond the file's size: summary and metadata [bytes].
COPY_MARGIN = 1 << 20


@dataclass
class FileRepair:
    """What :func:`repair_bag` did to one file.

    Attributes
    ----------
    mcap_path : str
        The file (now finished).
    mode : str
        ``'complete'`` (had its summary; left alone), ``'rewritten'`` or ``'sealed'``
        (in place, for lack of room).
    backup_path : str or None
        Where the original went (``'rewritten'`` only).
    chunks : int
        Complete chunks recovered.
    counts : dict
        Messages per topic in the file.
    valid_bytes, total_bytes : int
        Length of the intact prefix and of the whole original file [bytes].
    stop_reason : str
        Why reading stopped (e.g. ``'record (opcode 0x06) cut short'``).
    """

    mcap_path: str
    mode: str
    backup_path: str = None
    chunks: int = 0
    counts: dict = field(default_factory=dict)
    valid_bytes: int = 0
    total_bytes: int = 0
    stop_reason: str = ''

    def __str__(self):  # noqa: D105
        n = sum(self.counts.values())
        if self.mode == 'complete':
            return f'{self.mcap_path}: already finished ({n} messages)'
        head = (f'{self.mcap_path}: recovered {n} messages in {self.chunks} chunks '
                f'({self.valid_bytes} of {self.total_bytes} bytes intact; stopped at: '
                f'{self.stop_reason}); ')
        if self.mode == 'rewritten':
            return head + f'original kept as {self.backup_path}'
        return head + 'sealed in place (no room on the disk for a rewritten copy)'


@dataclass
class RepairReport:
    """What :func:`repair_bag` did: one :class:`FileRepair` per file, in recording order."""

    bag_dir: str
    files: list

    @property
    def was_complete(self):
        """Return whether every file had its summary already."""
        return all(f.mode == 'complete' for f in self.files)

    @property
    def counts(self):
        """Return the messages per topic over all files."""
        out = {}
        for f in self.files:
            for topic, n in f.counts.items():
                out[topic] = out.get(topic, 0) + n
        return out

    @property
    def messages(self):
        """Return the number of messages in the repaired bag."""
        return sum(self.counts.values())

    @property
    def stop_reason(self):
        """Return why reading stopped, for the files that were repaired."""
        return '; '.join(f.stop_reason for f in self.files if f.mode != 'complete')

    def __str__(self):  # noqa: D105
        lines = [str(f) for f in self.files] + [f'metadata.yaml rewritten in {self.bag_dir}']
        lines += [f'  {t}: {n}' for t, n in sorted(self.counts.items())]
        return '\n'.join(lines)


def _scan_file(mcap_path, state, writer=None):
    """Scan a file's intact records; copy them into ``writer`` if given; returns counts."""
    schemas, channels, counts = {}, {}, {}
    with open(mcap_path, 'rb') as stream:
        for record in scan_records(stream, state):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
                schema = schemas.get(record.schema_id)
                if writer is not None and schema is not None:
                    writer.add_topic(record.topic, schema.name,
                                     record.metadata.get('offered_qos_profiles', ''),
                                     type_hash=record.metadata.get('topic_type_hash', ''),
                                     definition=schema.data.decode('utf-8'))
            elif isinstance(record, Message) and record.channel_id in channels:
                topic = channels[record.channel_id].topic
                if writer is None:
                    counts[topic] = counts.get(topic, 0) + 1
                elif topic in writer.topics:
                    writer.write(topic, record.data, record.log_time, record.publish_time,
                                 record.sequence)
    return writer.counts if writer is not None else counts


def _rewrite(mcap_path, compression, chunk_size, total):
    """Rewrite a cut file as a finished one; the original becomes the backup."""
    backup = mcap_path + BACKUP_SUFFIX
    if os.path.exists(backup):
        raise BagError(f'{backup} exists already; move it away before repairing again')
    os.rename(mcap_path, backup)
    state = ScanState()
    try:
        with BagWriter(os.path.dirname(mcap_path), compression, chunk_size,
                       file_name=os.path.basename(mcap_path),
                       write_metadata_file=False) as writer:
            counts = _scan_file(backup, state, writer)
    except BaseException:
        if os.path.exists(mcap_path):
            os.remove(mcap_path)
        os.rename(backup, mcap_path)
        raise
    return FileRepair(mcap_path, 'rewritten', backup, state.chunks, counts,
                      state.valid_bytes, total, state.stop_reason)


def _seal(mcap_path, total):
    """Truncate a cut file to its intact prefix and end it with a footer, in place."""
    state = ScanState()
    counts = _scan_file(mcap_path, state)
    if not is_sealed(mcap_path):
        tail = seal_bytes()
        if state.data_end:  # the data-end record is there; only the footer is missing
            tail = tail[13:]
        with open(mcap_path, 'r+b') as stream:
            stream.truncate(state.valid_bytes)
            stream.seek(state.valid_bytes)
            stream.write(tail)
    return FileRepair(mcap_path, 'sealed', None, state.chunks, counts, state.valid_bytes,
                      total, state.stop_reason)


def repair_file(mcap_path, compression='zstd', chunk_size=DEFAULT_CHUNK_SIZE, in_place=None):
    """Finish one MCAP file of a bag (see the module docstring); returns a :class:`FileRepair`.

    ``in_place``: ``None`` rewrites when the filesystem has room for a copy, else
    seals in place; ``True`` / ``False`` force one way.
    """
    total = os.path.getsize(mcap_path)
    if has_summary(mcap_path):
        return FileRepair(mcap_path, 'complete', counts={
            t: i.message_count for t, i in topic_info(mcap_path).items()},
            valid_bytes=total, total_bytes=total, stop_reason='footer')
    with open(mcap_path, 'rb') as stream:
        if stream.read(len(MCAP0_MAGIC)) != MCAP0_MAGIC:
            raise BagError(f'{mcap_path} is not an MCAP file (bad magic)')
    if in_place is None:
        in_place = free_bytes(os.path.dirname(mcap_path)) < total + COPY_MARGIN
    if not in_place:
        try:
            return _rewrite(mcap_path, compression, chunk_size, total)
        except OSError as exc:
            if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
                raise
    return _seal(mcap_path, total)


def _bag_files(path, files):
    """All files of the bag a path belongs to (a file listed in its directory's metadata)."""
    bag_dir = os.path.dirname(os.path.abspath(files[0]))
    listed = (read_metadata(bag_dir) or {}).get('relative_file_paths') or []
    if os.path.isfile(path) and os.path.basename(files[0]) in listed:
        return bag_dir, mcap_files(bag_dir)
    return bag_dir, files


def _rewrite_metadata(bag_dir, files):
    """Write ``metadata.yaml`` listing ``files``, counted from the files themselves."""
    stats, topics = [], {}
    for path in files:
        times = [m.log_time_ns for m in iter_raw(path, log_time_order=False)]
        stats.append(file_stats(os.path.basename(path), min(times, default=None),
                                max(times, default=None), len(times)))
        for t in topic_info(path).values():
            entry = topics.setdefault(t.name, {
                'name': t.name, 'type': t.type, 'offered_qos_profiles': t.offered_qos_profiles,
                'type_description_hash': t.type_description_hash, 'message_count': 0})
            entry['message_count'] += t.message_count
    write_metadata(bag_dir, build_metadata(stats, list(topics.values())))


def repair_bag(path, compression='zstd', chunk_size=DEFAULT_CHUNK_SIZE, in_place=None):
    """Make a bag cut short readable again; see the module docstring.

    Parameters
    ----------
    path : str
        Bag directory or one of its ``.mcap`` files.
    compression : {'zstd', 'lz4', 'none'}
        Chunk compression of rewritten files.
    chunk_size : int
        Chunk size of rewritten files [bytes].
    in_place : bool or None
        See :func:`repair_file`.

    Returns
    -------
    RepairReport

    Raises
    ------
    BagError
        If the path is not a bag, not MCAP, or a backup is in the way.
    OSError
        If the directory cannot be written.
    """
    files = mcap_files(path)
    bag_dir, all_files = _bag_files(os.fspath(path), files)
    remove_leftover_reserve(bag_dir)
    results = [repair_file(f, compression, chunk_size, in_place) for f in files]
    _rewrite_metadata(bag_dir, all_files)
    return RepairReport(bag_dir, results)


def repair_main(argv=None):
    """Command line of ``diffbot bag-repair``; returns the exit code (2 on bad input)."""
    parser = argparse.ArgumentParser(
        prog='diffbot bag-repair',
        description='Rebuild finished MCAP files and metadata.yaml of a bag whose '
                    'recorder was killed or ran out of disk (keeps every complete chunk; '
                    f'an original is kept with the suffix {BACKUP_SUFFIX} when there is room '
                    'for a copy, else the file is sealed in place).')
    parser.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    parser.add_argument('--compression', choices=['zstd', 'lz4', 'none'], default='zstd',
                        help='chunk compression of rewritten files (default zstd)')
    parser.add_argument('--in-place', action='store_true',
                        help='seal cut files in place instead of rewriting them')
    args = parser.parse_args(argv)
    try:
        report = repair_bag(args.bag, args.compression, in_place=True if args.in_place else None)
    except (BagError, OSError) as exc:
        print(f'{parser.prog}: error: {exc}', file=sys.stderr)
        return 2
    print(report)
    return 0


if __name__ == '__main__':
    sys.exit(repair_main())

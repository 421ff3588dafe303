"""Read rosbag2 MCAP bags: ours, rosbag2's own, or a bare ``.mcap`` file.

A bag directory is resolved through its ``metadata.yaml`` (``relative_file_paths``,
several files for a split bag) or, without one, the ``*.mcap`` files in it in the
order of their index (``bag_2.mcap`` before ``bag_10.mcap``). The files of a split
bag are merged in log-time order, each opened only when its first message is due
(split files overlap only at their edges). A file without a summary (cut short by a
crash) is read record by record up to the last complete chunk, so a bag can be
inspected before :func:`.repair.repair_bag`.
Messages deserialize with ``rclpy.serialization`` and the class that
:func:`.msgdefs.message_class` imports by name.
"""
import glob
import heapq
import itertools
import os
import re
import struct
from collections import namedtuple

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Schema

from diffbot_interception.bag import msgdefs
from diffbot_interception.bag.metadata import METADATA_FILE_NAME
from diffbot_interception.bag.scan import BagError, ScanState, has_summary, is_sealed, scan_records  # noqa: F401

#: One stored message: ``data`` is CDR bytes, times in [ns since the epoch].
RawMessage = namedtuple('RawMessage', 'topic type data log_time_ns publish_time_ns')
#: One topic of a bag: ``offered_qos_profiles`` is the channel's YAML string.
TopicInfo = namedtuple('TopicInfo',
                       'name type offered_qos_profiles message_count type_description_hash')


def read_metadata(path):
    """Return the ``rosbag2_bagfile_information`` of a bag directory, or ``None``."""
    meta = os.path.join(path, METADATA_FILE_NAME) if os.path.isdir(path) else None
    if meta is None or not os.path.isfile(meta):
        return None
    with open(meta, encoding='utf-8') as stream:
        return (yaml.safe_load(stream) or {}).get('rosbag2_bagfile_information')


def mcap_files(path):
    """Return the MCAP files of a bag directory (recording order), ``[path]`` for a file.

    Raises
    ------
    BagError
        If the path does not exist or holds no MCAP file.
    """
    path = os.fspath(path)
    if os.path.isfile(path):
        return [path]
    if not os.path.isdir(path):
        raise BagError(f'no such bag: {path}')
    meta = read_metadata(path)
    names = (meta or {}).get('relative_file_paths') or []
    files = [os.path.join(path, n) for n in names if os.path.isfile(os.path.join(path, n))]
    if not files:
        files = sorted(glob.glob(os.path.join(path, '*.mcap')), key=_file_order)
    if not files:
        raise BagError(f'no .mcap file in bag directory {path}')
    unsupported = [f for f in files if not f.endswith('.mcap')]
    if unsupported:
        raise BagError(f'not an MCAP file (file-compressed bags are not supported): '
                       f'{unsupported[0]}')
    return files


def _file_order(file_name):
    """Sort key of a bag's files: name, then the number before ``.mcap`` as a number."""
    match = re.search(r'(\d+)\.mcap$', file_name)
    return (file_name[:match.start()], int(match.group(1))) if match else (file_name, -1)


def _first_log_time(file_name):
    """Return the earliest log time of a finished file from its summary [ns], else None."""
    try:
        with open(file_name, 'rb') as stream:
            summary = make_reader(stream).get_summary()
    except (McapError, ValueError, OSError, EOFError, struct.error):
        return None
    stats = summary.statistics if summary is not None else None
    return stats.message_start_time if stats is not None and stats.message_count else None


def _scan_messages(file_name, topics):
    schemas, channels = {}, {}
    with open(file_name, 'rb') as stream:
        for record in scan_records(stream, ScanState()):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif record.channel_id in channels:
                channel = channels[record.channel_id]
                if topics is None or channel.topic in topics:
                    yield schemas.get(channel.schema_id), channel, record


def _file_messages(file_name, topics, log_time_order, start_ns=None):
    """Yield (schema, channel, message) of one file, tolerating a missing summary.

    ``start_ns``: only messages logged at or after it [ns] (None: all).
    """
    if has_summary(file_name):
        with open(file_name, 'rb') as stream:
            yield from make_reader(stream).iter_messages(
                topics=topics, start_time=start_ns, log_time_order=log_time_order)
        return
    items = _scan_messages(file_name, topics)
    if start_ns is not None:
        items = (item for item in items if item[2].log_time >= start_ns)
    if log_time_order:
        items = sorted(items, key=lambda item: item[2].log_time)
    yield from items


def iter_raw(path, topics=None, log_time_order=True, start_ns=None):
    """Iterate over the stored messages of a bag, undecoded.

    Parameters
    ----------
    path : str
        Bag directory or ``.mcap`` file.
    topics : iterable of str, optional
        Only these topics (default all).
    log_time_order : bool
        Sort by log time within each file (else file order).
    start_ns : int, optional
        Only messages logged at or after this time [ns since the epoch].

    Yields
    ------
    RawMessage
        ``(topic, type 'pkg/msg/Type', data bytes, log_time_ns, publish_time_ns)``.
    """
    topics = None if topics is None else list(topics)
    files = mcap_files(path)
    if log_time_order and len(files) > 1:
        items = _merged(files, topics, start_ns)
    else:
        items = itertools.chain.from_iterable(
            _file_messages(f, topics, log_time_order, start_ns) for f in files)
    for schema, channel, message in items:
        yield RawMessage(channel.topic, _type_name(schema), bytes(message.data),
                         message.log_time, message.publish_time)


def _merged(files, topics, start_ns=None):
    """Yield the messages of several files in log-time order (ties: file order).

    A file is opened when the earliest pending message is not before its first log
    time (from its summary; a file without one is opened when reached), so only the
    files whose time ranges overlap are open at once.
    """
    heap, tie, starts = [], itertools.count(), [_first_log_time(f) for f in files]

    def push(items):
        item = next(items, None)
        if item is not None:
            heapq.heappush(heap, (item[2].log_time, next(tie), item, items))

    k = 0
    while heap or k < len(files):
        while k < len(files) and (not heap or starts[k] is None or starts[k] <= heap[0][0]):
            push(_file_messages(files[k], topics, True, start_ns))
            k += 1
        if heap:
            _, _, item, items = heapq.heappop(heap)
            yield item
            push(items)


def _type_name(schema):
    """Return ``pkg/msg/Type`` of a schema record ('' without one)."""
    if schema is None:
        return ''
    try:
        return msgdefs.canonical_type(schema.name)
    except ValueError:
        return schema.name


def _file_topics(file_name):
    """Return ``{topic: (channel, schema, count)}`` of one file."""
    if has_summary(file_name):
        with open(file_name, 'rb') as stream:
            summary = make_reader(stream).get_summary()
        if summary.statistics is not None:
            counts = summary.statistics.channel_message_counts
            return {c.topic: (c, summary.schemas.get(c.schema_id), counts.get(c.id, 0))
                    for c in summary.channels.values()}
    out = {}
    for schema, channel, _ in _file_messages(file_name, None, False):
        out.setdefault(channel.topic, [channel, schema, 0])[2] += 1
    return out


def topic_info(path):
    """Return the topics of a bag, ``{topic: TopicInfo}``, counted from its files."""
    out = {}
    for file_name in mcap_files(path):
        for name, (channel, schema, count) in _file_topics(file_name).items():
            old = out.get(name)
            out[name] = TopicInfo(
                name, _type_name(schema), channel.metadata.get('offered_qos_profiles', ''),
                count + (old.message_count if old else 0),
                channel.metadata.get('topic_type_hash', ''))
    return out


def topic_counts(path):
    """Return the messages per topic, ``{topic: count}``."""
    return {name: info.message_count for name, info in topic_info(path).items()}

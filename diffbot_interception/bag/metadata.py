"""``metadata.yaml`` of a rosbag2 bag directory (version 9), laid out as rosbag2 Jazzy writes it.

A split bag lists every file, in recording order, in ``relative_file_paths`` and in
``files`` (each with its own starting time, duration and message count); the topic
counts are the totals over all files.
"""
import os

import yaml

from diffbot_interception.bag.qos import FlatDumper

METADATA_FILE_NAME = 'metadata.yaml'
METADATA_VERSION = 9


class _Dumper(FlatDumper):
    """Indents block sequences under their key, as yaml-cpp (rosbag2) does."""

    def increase_indent(self, flow=False, indentless=False):
        return super().increase_indent(flow, False)


class _FastDumper(getattr(yaml, 'CSafeDumper', FlatDumper)):
    """libyaml's emitter (10x faster; its own layout), repeated values in full."""

    def ignore_aliases(self, data):  # noqa: D102
        return True


def file_stats(path, start_ns=None, end_ns=None, message_count=0):
    """Return one file's bookkeeping for :func:`build_metadata`.

    Parameters
    ----------
    path : str
        File name relative to the bag directory.
    start_ns, end_ns : int or None
        Earliest and latest log time in the file [ns]; ``None`` without a message.
    message_count : int
        Messages in the file.
    """
    return {'path': path, 'start_ns': start_ns, 'end_ns': end_ns,
            'message_count': int(message_count)}


def _span(start_ns, end_ns):
    """Return ``(starting_time, duration)`` mappings [ns] of a time range."""
    start = int(start_ns or 0)
    duration = int(end_ns - start_ns) if start_ns is not None else 0
    return {'nanoseconds_since_epoch': start}, {'nanoseconds': duration}


def offered_profiles(qos_yaml):
    """Return the ``offered_qos_profiles`` YAML string of a channel as a list."""
    return yaml.load(qos_yaml or '[]', Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader)) or []


def build_metadata(files, topics):
    """Return the ``rosbag2_bagfile_information`` mapping (version 9) of a bag.

    Parameters
    ----------
    files : list of dict
        :func:`file_stats` of every file, in recording order.
    topics : list of dict
        Each with ``name``, ``type``, ``offered_qos_profiles`` (YAML string, or the
        list :func:`offered_profiles` makes of it), ``type_description_hash`` and
        ``message_count`` (over all files).
    """
    starts = [f['start_ns'] for f in files if f['start_ns'] is not None]
    ends = [f['end_ns'] for f in files if f['end_ns'] is not None]
    start, duration = _span(min(starts, default=None), max(ends, default=None))
    entries = []
    for f in files:
        f_start, f_duration = _span(f['start_ns'], f['end_ns'])
        entries.append({'path': f['path'], 'starting_time': f_start, 'duration': f_duration,
                        'message_count': f['message_count']})
    return {'rosbag2_bagfile_information': {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': duration,
        'starting_time': start,
        'message_count': sum(t['message_count'] for t in topics),
        'topics_with_message_count': [{
            'topic_metadata': {
                'name': t['name'], 'type': t['type'], 'serialization_format': 'cdr',
                'offered_qos_profiles': t['offered_qos_profiles']
                if isinstance(t['offered_qos_profiles'], list)
                else offered_profiles(t['offered_qos_profiles']),
                'type_description_hash': t.get('type_description_hash', '')},
            'message_count': t['message_count']} for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f['path'] for f in files],
        'files': entries,
        'custom_data': {},
        'ros_distro': 'jazzy',
    }}


def metadata_yaml(metadata, fast=False):
    """Return the YAML text of a metadata mapping, laid out like rosbag2's.

    ``fast``: libyaml's layout instead (for the metadata record inside each MCAP
    file, which only programs read; written at every split).
    """
    return yaml.dump(metadata, Dumper=_FastDumper if fast else _Dumper, sort_keys=False,
                     default_flow_style=False)


def write_metadata(bag_dir, metadata):
    """Write ``metadata.yaml`` atomically (temporary file, then rename); returns its path."""
    path = os.path.join(bag_dir, METADATA_FILE_NAME)
    tmp = path + '.tmp'
    try:
        with open(tmp, 'w', encoding='utf-8') as stream:
            stream.write(metadata_yaml(metadata))
        os.replace(tmp, path)
    except OSError:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return path

"""What of a bag can be read before it is played: its start, and its files cut short.

A recorder killed mid-run (or a copy cut off) leaves an MCAP file without its summary
that ends inside a record; everything before that record is intact.  :func:`survey`
reads each such file once, record by record (:func:`.scan.scan_records`), and reports
where its readable part ends (:class:`Cut`); a file with no message readable at all,
or that is not MCAP, raises :class:`.scan.BagError` naming it.  Finished files are
judged by their summary alone.
"""
import os
import struct
from collections import namedtuple

from mcap.exceptions import McapError
from mcap.reader import make_reader

from diffbot_interception.bag.reader import mcap_files
from diffbot_interception.bag.scan import BagError, ScanState, has_summary, scan_records

#: A file cut short: its readable prefix [bytes] of its size [bytes], why the scan
#: stopped, the messages before that, and the last one's log time [ns] (None if none).
Cut = namedtuple('Cut', 'file valid_bytes total_bytes reason messages last_log_time_ns')
#: ``start_ns``, ``end_ns``: earliest and latest log time of the bag [ns] (None without
#: messages); ``cuts``: the files cut short, in bag order.
Survey = namedtuple('Survey', 'start_ns end_ns cuts')


def _summary_span(file_name):
    """Return ``(first, last)`` log time of a finished file from its summary [ns], or Nones."""
    try:
        with open(file_name, 'rb') as stream:
            stats = make_reader(stream).get_summary().statistics
    except (McapError, ValueError, OSError, EOFError, struct.error, AttributeError):
        return None, None
    if stats is None or not stats.message_count:
        return None, None
    return stats.message_start_time, stats.message_end_time


def _scan_file(file_name):
    """Return ``(Cut or None, first, last log time or None)`` of a file without a summary."""
    state, count, first, last = ScanState(), 0, None, None
    size = os.path.getsize(file_name)
    if size == 0:
        raise BagError(f'{file_name}: empty file (0 bytes), nothing readable')
    with open(file_name, 'rb') as stream:
        try:
            for record in scan_records(stream, state):
                if hasattr(record, 'log_time'):
                    count += 1
                    first = record.log_time if first is None else min(first, record.log_time)
                    last = record.log_time if last is None else max(last, record.log_time)
        except BagError as exc:
            raise BagError(f'{file_name}: {exc}') from None
    if state.stop_reason == 'data end':
        return None, first, last
    return Cut(file_name, state.valid_bytes, size, state.stop_reason, count, last), first, last


def survey(path):
    """Return the :data:`Survey` of a bag directory or ``.mcap`` file.

    Raises
    ------
    BagError
        A file that is not MCAP or is empty, or a bag whose every file is cut short
        before its first message (the message names the file and where it ends).
    """
    start = end = None
    cuts, readable = [], False
    for file_name in mcap_files(path):
        if has_summary(file_name):
            first, last = _summary_span(file_name)
        else:
            cut, first, last = _scan_file(file_name)
            if cut is not None:
                cuts.append(cut)
        if first is not None:
            readable = True
            start = first if start is None else min(start, first)
            end = last if end is None else max(end, last)
    if not readable and cuts:
        cut = cuts[0]
        raise BagError(f'{cut.file}: nothing readable: it ends at byte {cut.valid_bytes:,} of '
                       f'{cut.total_bytes:,} ({cut.reason}) before its first message')
    return Survey(start, end, cuts)


def describe_cut(cut, start_ns):
    """Return one line saying where a cut file's readable part ends."""
    if cut.messages == 0:
        return (f'{cut.file} is cut short with nothing readable (ends at byte '
                f'{cut.valid_bytes:,} of {cut.total_bytes:,}: {cut.reason}); skipping it')
    at = '' if start_ns is None else f', up to {(cut.last_log_time_ns - start_ns) * 1e-9:.3f} s ' \
                                     'into the bag'
    return (f'{cut.file} is cut short (a killed recorder?): playing its first '
            f'{cut.valid_bytes:,} of {cut.total_bytes:,} bytes ({cut.messages} messages{at}); '
            f'the rest is unreadable ({cut.reason}); `diffbot bag-repair` finishes the bag')

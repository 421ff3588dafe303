"""The recorder's bookkeeping, free of ROS nodes: counts, gaps, limits, a writer that may fail.

:class:`Recording` wraps a :class:`.writer.BagWriter` for a live recorder. It counts
the messages received per topic whether or not they can be written, counts the
messages the middleware lost before the recorder took them (gaps in each
publisher's sequence numbers, :mod:`.sequences`), drops the duplicates two
subscriptions of one topic deliver while the recorder replaces one by the other, and
splits the bag by size or duration. A recording never takes a running graph down:

- the first ``OSError`` or bad setting (unwritable path, full disk) is reported once
  through ``on_error``; the file is ended at its last whole chunk (repairable with
  :func:`.repair.repair_bag`) and nothing more is written;
- when the bag reaches ``max_total_size`` or the filesystem's free space falls below
  ``min_free_space``, that is reported once and the bag is closed properly;
- either way it goes on counting, and a :class:`.space.SpaceReserve` gives the last
  writes their room on a full disk.
"""
import os
import time

from diffbot_interception.bag.qos import qos_profiles_yaml
from diffbot_interception.bag.sequences import PublisherSequences
from diffbot_interception.bag.space import SpaceReserve, free_bytes
from diffbot_interception.bag.writer import DEFAULT_CHUNK_SIZE, BagWriter


def _size_text(n):
    return f'{n} bytes ({n / 2**20:.3g} MiB)'


class Recording:
    """Bookkeeping of one live recording.

    Parameters
    ----------
    bag_path : str
        Bag directory (required: an empty path is reported as the error).
    on_error : callable
        Called with a one-line message when the bag stops being written (once).
    compression : str
        ``'zstd'``, ``'lz4'`` or ``'none'``.
    chunk_size : int
        Uncompressed chunk size [bytes].
    max_bag_size, max_bag_duration : int, float
        Split a file at this size [bytes] or duration [s]; 0: never.
    max_files : int
        Rotation: keep the newest this many files of a split bag, deleting the oldest
        first (0: keep all).
    max_total_size, min_free_space : int
        Stop writing when the bag reaches this size, or the free space of its
        filesystem falls below this [bytes]; 0: no such limit.
    publisher_count : callable, optional
        ``publisher_count(topic)``: publishers of a topic now (default 1).
    """

    def __init__(self, bag_path, on_error, *, compression='zstd', chunk_size=DEFAULT_CHUNK_SIZE,
                 max_bag_size=0, max_bag_duration=0.0, max_total_size=0, min_free_space=0,
                 publisher_count=None, max_files=0):
        self.bag_path, self._on_error = bag_path, on_error
        self.counts, self.gaps, self.other_types = {}, {}, {}
        #: name -> (type, offers) of each added topic; ``taps`` get every topic added and
        #: every message recorded (``tap.add_topic(name, type, offers)``, ``tap.message(topic,
        #: data)``): the live Foxglove view of a composed run (:mod:`..foxglove.tap`)
        self.added, self.taps = {}, []
        self._sequences, self._seen = {}, {}
        self._publisher_count = publisher_count or (lambda topic: 1)
        self._cap, self._floor, self._checked = int(max_total_size), int(min_free_space), -1
        self.writer = self.error = self.stopped = self._reserve = None
        self._aborted = False
        try:
            if not bag_path:
                raise ValueError('parameter bag_path is required')
            os.makedirs(bag_path, exist_ok=True)
            self._reserve = SpaceReserve(bag_path)
            self.writer = BagWriter(bag_path, compression, chunk_size,
                                    max_file_size=max_bag_size,
                                    max_file_duration=max_bag_duration,
                                    max_files=max_files)
        except (OSError, ValueError) as exc:
            self._fail(exc)
            return
        self._check_limits()

    def _fail(self, exc):
        if self.error is None:
            self.error = exc
            detail = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            where = getattr(exc, 'filename', None) or self.bag_path
            where = f' {where!s}' if where else ''
            self._on_error(f'cannot write bag{where}: {detail}; '
                           'recording stopped, the graph keeps running')
        self._release()  # first: room for the footer on a full disk
        if self.writer is not None:
            self.writer.abort()
            self._aborted = True
        self.writer = None

    def _stop(self, reason):
        """Close the bag properly and write no more (a limit was reached)."""
        self.stopped = reason
        self._on_error(f'recording stopped: {reason}; bag {self.bag_path} closed, '
                       'the graph keeps running')
        self._release()
        writer, self.writer = self.writer, None
        try:
            writer.close()
        except OSError as exc:
            self.writer = writer
            self._fail(exc)

    def _release(self):
        if self._reserve is not None:
            self._reserve.release()
            self._reserve = None

    def _check_limits(self):
        """Stop at ``max_total_size``; check the free space when bytes reached the disk."""
        writer = self.writer
        if self._cap and writer.size >= self._cap:
            self._stop(f'the bag reached recorder.max_total_size = {_size_text(self._cap)}')
        elif self._floor and writer.bytes_written != self._checked:
            self._checked = writer.bytes_written
            try:
                free = free_bytes(self.bag_path)
            except OSError as exc:
                self._fail(exc)
                return
            if free < self._floor:
                self._stop(f'free space on its filesystem, {_size_text(free)}, fell below '
                           f'recorder.min_free_space = {_size_text(self._floor)}')

    def add_topic(self, name, type_str, offers):
        """Start counting a topic and add it to the bag.

        Parameters
        ----------
        name, type_str : str
            Topic and ``pkg/msg/Type``.
        offers : list of rclpy.topic_endpoint_info.TopicEndpointInfo
            Its publishers of that type (QoS profiles and type hash go into the bag).

        Raises
        ------
        msgdefs.DefinitionNotFoundError
            Without an installed definition (the topic is not counted then).
        """
        if self.writer is not None:
            try:
                self.writer.add_topic(name, type_str,
                                      qos_profiles_yaml([o.qos_profile for o in offers]),
                                      type_hash=str(offers[0].topic_type_hash) if offers else None)
            except OSError as exc:
                self._fail(exc)
        self.counts[name], self.gaps[name] = 0, 0
        self._sequences[name] = PublisherSequences(lambda: self._publisher_count(name))
        self.added[name] = (type_str, offers)
        for tap in self.taps:
            tap.add_topic(name, type_str, offers)

    def note_other_type(self, topic, type_str):
        """Note a publisher of another type on a recorded topic; True the first time."""
        seen = self.other_types.setdefault(topic, set())
        new = type_str not in seen
        seen.add(type_str)
        return new

    def start_overlap(self, topic):
        """Two subscriptions of ``topic`` are about to deliver: drop repeated messages."""
        self._seen.setdefault(topic, set())

    def end_overlap(self, topic):
        """One subscription again: stop looking for repeats."""
        self._seen.pop(topic, None)

    def record(self, topic, data, info):
        """Count and write one raw message; returns False for a repeat (dropped).

        Parameters
        ----------
        topic : str
            An added topic.
        data : bytes
            CDR bytes.
        info : dict
            rclpy MessageInfo: ``received_timestamp`` becomes the log time,
            ``source_timestamp`` the publish time [ns]; ``publication_sequence_number``
            reveals gaps and, with the source time, repeats.
        """
        seq = info.get('publication_sequence_number')
        seen = self._seen.get(topic)
        if seen is not None:
            key = (info.get('source_timestamp'), seq)
            if key in seen:
                return False
            seen.add(key)
        for tap in self.taps:
            tap.message(topic, data)
        self.counts[topic] += 1
        self.gaps[topic] += self._sequences[topic].add(seq)
        if self.writer is None:
            return True
        recv = info.get('received_timestamp') or time.time_ns()
        try:
            self.writer.write(topic, data, recv, info.get('source_timestamp') or recv)
        except OSError as exc:
            self._fail(exc)
            return True
        self._check_limits()
        return True

    def flush(self):
        """Finish the open chunk (bounds what a crash can lose in time)."""
        if self.writer is None:
            return
        try:
            self.writer.flush()
        except OSError as exc:
            self._fail(exc)
            return
        self._check_limits()

    def close(self):
        """Finish the bag; returns report lines (per-topic counts, gaps, bag state)."""
        self._release()
        try:
            if self.writer is not None:
                self.writer.close()
        except OSError as exc:
            self._fail(exc)
        lines = []
        for topic in sorted(self.counts):
            gap = f', {self.gaps[topic]} missed' if self.gaps[topic] else ''
            other = ''.join(f', type {t} not recorded' for t in sorted(self.other_types.get(topic, ())))
            lines.append(f'{topic}: {self.counts[topic]} received{gap}{other}')
        lines.append(self._state())
        return lines

    def _state(self):
        if self._aborted:
            return (f'bag cut short by the error: {self.bag_path}; '
                    f'run: diffbot bag-repair {self.bag_path}')
        if self.error is not None:
            return 'bag not written'
        if self.stopped:
            return f'bag closed early ({self.stopped}): {self.bag_path}'
        return f'bag closed: {self.bag_path}'

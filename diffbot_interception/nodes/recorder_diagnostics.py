"""The recorder's /diagnostics: messages received, written and missed, bytes, write errors.

A separate hook so that the recorder node needs one line at the end of its
``__init__``, ``self.diagnostics = attach(self)``; it reads what :class:`..bag.recording.Recording` already keeps:
``counts`` (received per topic), ``gaps`` (missed by the middleware), ``error`` (the
first write error), ``writer.counts`` (written to the open bag file) and the bag
directory's ``*.mcap`` files (bytes on disk).  ERROR once the bag cannot be written,
WARN when messages were missed in the last second.

Missed messages are counted on topics with one publisher only: the gaps come from each
message's publication sequence number, which is per publisher, and rclpy's message info
does not say which publisher sent a message, so on /diagnostics or /parameter_events
(one publisher per node) interleaved senders look like gaps.
"""
from __future__ import annotations

import os

from diffbot_interception.nodes.diagnostics import ERROR, WARN, Diagnostics

RECEIVED, MISSED, WRITTEN = 'messages received', 'messages missed', 'messages written'


def bag_bytes(path) -> int:
    """Bytes of the ``*.mcap`` files in the bag directory ``path`` (0 if none)."""
    try:
        with os.scandir(path) as entries:
            return sum(e.stat().st_size for e in entries if e.name.endswith('.mcap'))
    except OSError:
        return 0


class RecorderDiagnostics:
    """Counts of ``node.recording`` as the recorder's status (see the module docstring)."""

    def __init__(self, node):
        self.node = node
        self.written = 0  # kept when the writer goes (after a write error)
        self.shared = set()  # topics seen with several publishers
        self.diagnostics = Diagnostics(node, self.diagnose)

    def _single(self, topic: str) -> bool:
        if topic not in self.shared and len(self.node.get_publishers_info_by_topic(topic)) > 1:
            self.shared.add(topic)
        return topic not in self.shared

    def diagnose(self, d) -> tuple:
        rec = self.node.recording
        if rec.writer is not None:
            self.written = sum(rec.writer.counts.values())
        d.set(RECEIVED, sum(rec.counts.values()))
        d.set(MISSED, sum(n for topic, n in rec.gaps.items() if self._single(topic)))
        d.set(WRITTEN, self.written)
        checks = []
        if rec.error is not None:
            checks.append((ERROR, f'bag not written: {rec.error}'))
        if d.delta(MISSED):
            checks.append((WARN, f'{d.delta(MISSED)} messages missed'))
        values = {key: d.total(key) for key in (RECEIVED, WRITTEN, MISSED)}
        values.update({'write rate [1/s]': d.rate(WRITTEN), 'topics': len(rec.counts),
                       'bytes': bag_bytes(rec.bag_path), 'write errors': int(rec.error is not None),
                       'bag': rec.bag_path})
        return checks, values


def attach(node) -> Diagnostics:
    """Give a recorder node (with a ``recording``) its 1 Hz /diagnostics status."""
    return RecorderDiagnostics(node).diagnostics

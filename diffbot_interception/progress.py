"""Lockstep progress between the nodes and bringup, and the stall it reveals.

bringup sets ``DIFFBOT_PROGRESS_DIR``.  Every node it starts writes
``<dir>/<node name>.json`` = ``{"beat": n, "stamps": {topic: latest stamp [ns]}}`` at most
every :data:`PERIOD` seconds from its spin loop, so a node that hangs or is stopped
stops beating.  :class:`StallWatch` (in bringup) reads the files: when the plant's
/odom stamp has not moved for ``timeout`` seconds it names the node whose output
stopped: one that no longer beats, else the first of the chain reference ->
error_transform -> controller that has not answered the plant's current step, else
the plant itself.  Plain files, no ROS: bringup needs no graph connection of its own.
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

ENV = 'DIFFBOT_PROGRESS_DIR'
PERIOD = 0.25  # [s] between a node's writes
SILENT = 2.0   # [s] without a new beat: the node does not respond
START_GATE = 10.0  # [s] longest the plant waits for subscribers before step 0 (its start gate)
#: (node, topic) of the lockstep chain after the plant's /odom, in order
CHAIN = (('reference', 'reference'), ('error_transform', 'tracking_error'),
         ('controller', 'cmd_vel'))


class ProgressWriter:
    """A node's side: ``maybe_write(stamps)`` at most every PERIOD seconds."""

    def __init__(self, directory, name: str):
        self.path = Path(directory) / f'{name}.json'
        self.beat, self.next_at = 0, 0.0

    @classmethod
    def from_env(cls, name: str):
        """The writer bringup asked for, or None for a node started alone."""
        directory = os.environ.get(ENV)
        return cls(directory, name) if directory else None

    def maybe_write(self, stamps: dict) -> None:
        now = time.monotonic()
        if now < self.next_at:
            return
        self.next_at, self.beat = now + PERIOD, self.beat + 1
        tmp = self.path.with_suffix('.tmp')
        try:
            tmp.write_text(json.dumps({'beat': self.beat, 'stamps': stamps}))
            os.replace(tmp, self.path)
        except OSError:  # progress is advisory: never stop a node for it
            pass


def read_progress(directory, name: str) -> dict | None:
    """``{"beat", "stamps"}`` last written by node ``name``, or None."""
    try:
        return json.loads((Path(directory) / f'{name}.json').read_text())
    except (OSError, ValueError):
        return None


class StallWatch:
    """bringup's side: detects that the plant's step stopped moving, names the culprit.

    ``start_grace`` [s]: time allowed before the first step (the plant's start gate).
    """

    def __init__(self, directory, timeout: float, start_grace: float = 10.0):
        self.directory, self.timeout = directory, timeout
        self.step, self.moved_at = None, time.monotonic() + start_grace
        self.beats: dict[str, tuple[int, float]] = {}
        self.plant_seen_at = None  # [s] monotonic time of the plant's first beat

    def _beat_age(self, name, info, now) -> float:
        beat = None if info is None else info.get('beat')
        last = self.beats.get(name)
        if last is None or last[0] != beat:
            self.beats[name] = (beat, now)
            return 0.0
        return now - last[1]

    def check(self, now: float | None = None):
        """None while steps advance; else ``(node, reason)`` once stalled for ``timeout``."""
        now = time.monotonic() if now is None else now
        infos = {n: read_progress(self.directory, n) for n in ('plant',) + tuple(c[0] for c in CHAIN)}
        ages = {n: self._beat_age(n, info, now) for n, info in infos.items()}
        step = ((infos['plant'] or {}).get('stamps') or {}).get('odom')
        if step is not None and step != self.step:
            self.step, self.moved_at = step, now
        if step is None and infos['plant'] is not None:  # alive, in its start gate (bounded)
            if self.plant_seen_at is None:
                self.plant_seen_at = now
            self.moved_at = max(self.moved_at, self.plant_seen_at + START_GATE + 1.0)
        if now - self.moved_at < self.timeout:
            return None
        for name, age in ages.items():
            if age >= SILENT:
                return name, f'it has not responded for {age:.1f} s (stopped or hung)'
        if step is None:
            return 'plant', 'it never published /odom'
        for name, topic in CHAIN:
            latest = ((infos[name] or {}).get('stamps') or {}).get(topic)
            if latest is None or latest < step:
                last = 'nothing' if latest is None else f'stamp {latest * 1e-9:.3f} s'
                return name, (f'its /{topic} stopped (last: {last}) while the plant waits '
                              f'at {step * 1e-9:.3f} s')
        return 'plant', f'its /odom stopped at {step * 1e-9:.3f} s although the step was answered'

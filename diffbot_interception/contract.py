"""What bringup and the processes it starts must agree on (no ROS import: both sides use it).

- The graph: :data:`NODES`, in start order; :data:`END_MARK`, the first words of the
  composed process's last line (bringup's supervisor quotes it).
- The parent watch: bringup puts its pid in :data:`PARENT_ENV`; a node it started ends
  with it (:mod:`diffbot_interception.nodes.lifeline`).
- Lockstep progress: bringup sets :data:`ENV` (``DIFFBOT_PROGRESS_DIR``).  Every node it
  starts writes ``<dir>/<node name>.json`` = ``{"beat": n, "stamps": {topic: latest stamp
  [ns]}}`` at most every :data:`PERIOD` seconds from its spin loop (:class:`ProgressWriter`),
  so a node that hangs or is stopped stops beating; bringup's stall watch
  (:mod:`diffbot_interception.launch.stall_watch`) reads them (:func:`read_progress`).
  Plain files, no ROS: bringup needs no graph connection of its own.
- QoS overrides (rclpy's ``qos_overrides.<topic>.<entity>.<policy>``):
  :func:`check_qos_override` is the one check, used by bringup on the config and by every
  node on its parameters.
"""
from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path

#: the graph's nodes in start order (listeners before the plant that drives them)
NODES = ('reference', 'error_transform', 'controller', 'plant')
#: the composed process's last line starts with this (bringup's supervisor quotes it)
END_MARK = 'composed: end: '
#: environment variable: the pid of the bringup that started this process
PARENT_ENV = 'DIFFBOT_SUPERVISOR_PID'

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


class ArgumentError(ValueError):
    """A domain, discovery range, namespace or remap that cannot be used (one line)."""


#: the QoS policies our nodes declare for overriding (rclpy's default policies)
QOS_POLICIES = {'reliability': ('reliable', 'best_effort', 'system_default'),
                'history': ('keep_last', 'keep_all', 'system_default'), 'depth': None}
QOS_NAME = re.compile(r'^qos_overrides\.(?P<topic>/[^.]*)\.(?P<entity>publisher|subscription)'
                      r'(?:_\w+)?\.(?P<policy>\w+)$')


def check_qos_override(name: str, value, topics=None) -> None:
    """Refuse a malformed ``qos_overrides.<topic>.<publisher|subscription>.<policy>``, a
    policy or value our nodes do not take, or (given ``topics``) a topic not in the graph."""
    match = QOS_NAME.match(name)
    if match is None:
        raise ArgumentError(f'parameter {name!r}: expected qos_overrides.<absolute topic>.'
                            '<publisher|subscription>.<policy>')
    policy, topic = match['policy'], match['topic']
    if policy not in QOS_POLICIES:
        raise ArgumentError(f'parameter {name!r}: the nodes take QoS overrides of '
                            f'{", ".join(QOS_POLICIES)} only')
    allowed = QOS_POLICIES[policy]
    if allowed is None:
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ArgumentError(f'parameter {name!r} = {value!r}: depth must be an integer >= 0')
    elif value not in allowed:
        raise ArgumentError(f'parameter {name!r} = {value!r}: allowed {" | ".join(allowed)}')
    if topics is not None and topic not in topics:
        raise ArgumentError(f'parameter {name!r}: no topic {topic} in this graph; its topics: '
                            f'{", ".join(sorted(topics))}')

"""bringup's stall watch: the lockstep step stopped moving; which node stopped it.

Reads the progress files every node writes (:mod:`diffbot_interception.contract`): when
the plant's /odom stamp has not moved for ``timeout`` seconds it names the node whose
output stopped: the first of the chain reference -> error_transform -> controller that has
not answered the plant's current step (silent or not: the plant, waiting for it, may stop
beating too on a loaded machine, or blocked sending to a stopped reader), else the node
silent longest (it stopped first), else the plant itself.
"""
from __future__ import annotations

import time

from diffbot_interception.contract import CHAIN, SILENT, START_GATE, read_progress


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
        behind = self._behind(infos, step)
        silent = {n: age for n, age in ages.items() if age >= SILENT}
        if behind:  # the first chain node that has not answered the step stopped it
            name, latest = behind[0]
            if name in silent:
                return name, f'it has not responded for {silent[name]:.1f} s (stopped or hung)'
            last = 'nothing' if latest is None else f'stamp {latest * 1e-9:.3f} s'
            return name, (f'its /{dict(CHAIN)[name]} stopped (last: {last}) while the plant '
                          f'waits at {step * 1e-9:.3f} s')
        if silent:  # the node silent longest stopped first
            name = max(silent, key=silent.get)
            return name, f'it has not responded for {silent[name]:.1f} s (stopped or hung)'
        if step is None:
            return 'plant', 'it never published /odom'
        return 'plant', f'its /odom stopped at {step * 1e-9:.3f} s although the step was answered'

    @staticmethod
    def _behind(infos, step) -> list:
        """``[(node, latest stamp)]`` of the chain nodes that have not answered ``step``, in order."""
        if step is None:
            return []
        out = []
        for name, topic in CHAIN:
            latest = ((infos[name] or {}).get('stamps') or {}).get(topic)
            if latest is None or latest < step:
                out.append((name, latest))
        return out

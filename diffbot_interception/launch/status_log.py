"""The worst /diagnostics status of a run, read from the nodes' logs, for bringup.

Every node logs a change of its diagnostics level as ``diagnostics: LEVEL: message``
(:mod:`.nodes.diagnostics`).  bringup already keeps one log per node and reads the
plant's progress line from it, so it reads these lines too rather than subscribing to
/diagnostics: it stays a plain process supervisor (no rclpy context, no DDS participant
in the graph it supervises, nothing to discover late or to hang on shutdown), and a
status is seen even from a node whose messages no longer get through.
"""
from __future__ import annotations

import re
from pathlib import Path

LEVELS = ('OK', 'WARN', 'ERROR')
_LINE = re.compile(r'diagnostics: (OK|WARN|ERROR): (.*)$')


class StatusLog:
    """Follows the logs ``{node: path}``; :meth:`worst` since the previous call."""

    def __init__(self, paths: dict):
        self.paths = {name: Path(p) for name, p in paths.items()}
        self.offsets = {name: 0 for name in self.paths}
        self.current: dict = {}  # node -> (level, message) of its latest line

    def _new_lines(self, name: str) -> list:
        try:
            with open(self.paths[name], 'rb') as fh:
                fh.seek(self.offsets[name])
                data = fh.read()
        except OSError:
            return []
        end = data.rfind(b'\n') + 1  # a line still being written waits for the next call
        self.offsets[name] += end
        return data[:end].decode(errors='replace').splitlines()

    def worst(self):
        """``(level name, node, message)`` of the worst status now or since the last call.

        A node's status lasts until it logs another, so one WARN between two calls is
        not lost; None before any node has reported.
        """
        seen = list(self.current.items())
        for name in self.paths:
            for line in self._new_lines(name):
                match = _LINE.search(line)
                if match:
                    self.current[name] = (LEVELS.index(match.group(1)), match.group(2))
                    seen.append((name, self.current[name]))
        if not seen:
            return None
        name, (level, message) = max(seen, key=lambda item: item[1][0])
        return LEVELS[level], name, message

    def summary(self) -> str:
        """``'diagnostics WARN (controller: guard activations: 3)'``, or '' before any report."""
        worst = self.worst()
        if worst is None:
            return ''
        level, name, message = worst
        return f'diagnostics {level}' if level == 'OK' else f'diagnostics {level} ({name}: {message})'

"""bringup --standing: the checks, the extra process and the progress lines of a standing session.

A standing session (README "Standing controller") runs until Ctrl-C/SIGTERM with a real driver: the
reference idles until a plan comes on ``path.topic`` or a goal on ``follow_path``, follows
it, idles again.  This module holds what bringup does differently for it, so that the timed
runs' code stays as it was.
"""
from __future__ import annotations

import json
from pathlib import Path

from diffbot_interception.contract import ArgumentError
from diffbot_interception.launch.supervisor import NodeProcess

NAVIGATIONS = 'navigations.jsonl'   #: the session's per-navigation metrics, in its run directory
FOLLOW_PATH_MODULE = 'diffbot_interception.nodes.follow_path_node'


def check(args, source_file: dict, overrides: dict) -> None:
    """Refuse what a standing session cannot be (ArgumentError, exit 2)."""
    if not args.no_plant:
        raise ArgumentError('--standing needs --no-plant: a standing controller drives a real '
                            "robot's driver (or a simulator) that serves cmd_vel and odom")
    if args.excite:
        raise ArgumentError('--standing and --excite exclude each other')
    if args.duration is not None:
        raise ArgumentError('--standing runs until stopped: leave out --duration')
    merged = {**source_file, **overrides}
    if merged.get('scenario.trajectory', 'circle') != 'path' or merged.get('path.file'):
        raise ArgumentError('--standing follows paths from a planner: set scenario.trajectory '
                            'to path and leave path.file empty (--set scenario.trajectory=path '
                            'path.file=)')


def overrides(run_dir: Path) -> dict:
    """The parameters bringup sets for a standing session."""
    return {'navigation.standing': True, 'navigation.log_file': str(run_dir / NAVIGATIONS)}


def follow_path_process(ros_args, params: Path, run_dir: Path) -> NodeProcess:
    """The follow_path action server, a process of its own (a big goal cannot stall control)."""
    return NodeProcess('follow_path', FOLLOW_PATH_MODULE, list(ros_args), params, run_dir, False)


class NavigationLines:
    """Prints each new ``navigation N: ...`` line of the reference node's log (bringup's
    progress output); called by the supervisor at each poll."""

    def __init__(self, log_path: Path):
        self.log_path, self.offset = log_path, 0

    def __call__(self) -> None:
        try:
            with open(self.log_path, 'rb') as fh:
                fh.seek(self.offset)
                data = fh.read()
        except OSError:
            return
        end = data.rfind(b'\n') + 1
        self.offset += end
        for line in data[:end].decode(errors='replace').splitlines():
            if ']: navigation ' in line:
                print('bringup: navigation ' + line.split(']: navigation ', 1)[1], flush=True)


def summary(run_dir: Path) -> str:
    """The session's closing line: how many navigations, by result."""
    path = run_dir / NAVIGATIONS
    try:
        records = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    except (OSError, ValueError):
        records = []
    counts: dict = {}
    for r in records:
        counts[r['result']] = counts.get(r['result'], 0) + 1
    detail = ', '.join(f'{n} {k}' for k, n in sorted(counts.items())) or 'none'
    return f'bringup: standing session ended: {len(records)} navigation(s) ({detail}); {path}'

"""Save a set of figures with two processes: a forked child draws every second one.

Drawing and PNG-encoding the five figures of a run is a second or two of one core
(issue 25: ``make run`` waited for them one after another while the machine's second
core idled).  :func:`save_figures` forks a child that draws every second figure while
this process draws the others; each figure is built by the same function from the same
arrays as before, so the files are what a serial draw writes.  It draws serially when
fork is not available, when only one figure or one job is asked for, or when this
process runs other threads (a fork copies only the calling thread, and a lock another
thread held would stay held in the child).  No ROS import.
"""
from __future__ import annotations

import os
import sys
import threading
import traceback
from pathlib import Path
from typing import Callable, Mapping


def _save(makers: Mapping[str, Callable], names, out: Path, dpi: int) -> None:
    for name in names:
        fig = makers[name]()
        fig.savefig(out / name, dpi=dpi)
        fig.clear()


def can_fork() -> bool:
    """True where a forked child may draw: fork exists and this process runs one thread."""
    return hasattr(os, 'fork') and threading.active_count() == 1


def save_figures(makers: Mapping[str, Callable], out: Path, dpi: int, jobs: int = 1) -> list[Path]:
    """Build each ``makers[name]()`` (a matplotlib Figure) and save it as ``out / name``.

    ``jobs`` 2 or more: a forked child draws every second figure meanwhile (see the module
    docstring for when it draws serially).  Returns the paths in the order of ``makers``.
    Raises RuntimeError naming the figures the child could not draw (its traceback on
    stderr); this process's own errors propagate after the child has ended.
    """
    names = list(makers)
    if jobs < 2 or len(names) < 2 or not can_fork():
        _save(makers, names, out, dpi)
        return [out / n for n in names]
    theirs, ours = names[1::2], names[0::2]
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child: draw, then leave without running the parent's exit handlers
        code = 0
        try:
            _save(makers, theirs, out, dpi)
        except BaseException:  # noqa: BLE001 - reported to the parent by the exit code
            traceback.print_exc()
            code = 1
        finally:
            sys.stderr.flush()
            os._exit(code)
    try:
        _save(makers, ours, out, dpi)
    finally:
        _, status = os.waitpid(pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f'drawing {", ".join(theirs)} failed in the forked process '
                           f'(exit status {os.waitstatus_to_exitcode(status)}; its error above)')
    return [out / n for n in names]

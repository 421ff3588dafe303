"""No orphans: a node started by bringup ends when bringup ends, however bringup died.

bringup puts its pid in ``DIFFBOT_SUPERVISOR_PID``.  A node it started asks the kernel
(Linux ``prctl(PR_SET_PDEATHSIG)``) for SIGTERM when bringup dies, so SIGKILL, the OOM
killer or a closed SSH session still stop it through its ordinary SIGTERM path (the
controller's final zero included).  :class:`ParentWatch` is the fallback where prctl is
not available: the node's spin loop checks that its parent is still bringup.
"""
from __future__ import annotations

import ctypes
import os
import signal
import sys

from diffbot_interception.contract import PARENT_ENV

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def set_parent_death_signal(sig: int = signal.SIGTERM) -> bool:
    """Ask for ``sig`` when the parent dies (Linux only); True if the kernel took it."""
    if not sys.platform.startswith('linux'):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


class ParentWatch:
    """Whether the process that started this one (``pid``) is still its parent."""

    def __init__(self, pid: int):
        self.pid = pid

    def lost(self) -> bool:
        """True once the parent has died (this process was re-parented)."""
        return os.getppid() != self.pid


def tie_to_supervisor(sig: int = signal.SIGTERM) -> ParentWatch | None:
    """Tie this process's life to bringup's, if bringup started it; else None.

    Sets the parent-death signal and returns the fallback watch.  If bringup already
    died before the signal was set, ``sig`` is raised at once.
    """
    value = os.environ.get(PARENT_ENV, '')
    if not value.isdigit():
        return None
    watch = ParentWatch(int(value))
    set_parent_death_signal(sig)
    if watch.lost():
        os.kill(os.getpid(), sig)
    return watch

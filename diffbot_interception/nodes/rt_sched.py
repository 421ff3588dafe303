"""Real-time scheduling of the control chain's processes (``ros.rt_priority``, issue 25 item 3).

At 100 Hz on a shared machine the odom -> cmd_vel tail is the scheduler's: a Python process
woken by DDS waits for a CPU slice behind whatever else runs (the recorder, other work).
ros2_control's controller_manager runs its loop under SCHED_FIFO for the same reason
(its ``thread_priority``, 50 by default, when the user may).  bringup passes the priority of
``ros.rt_priority`` to the chain's processes in realtime mode through :data:`RT_VAR`;
:func:`apply_from_env` sets it on the process's main thread when ``diffbot_interception.nodes``
is first imported (``python -m diffbot_interception.nodes.X``: before numpy's and rclpy's
imports and threads), so every thread the process creates afterwards inherits it.  The recorder keeps normal
scheduling (its own process, or in ``--composed`` its thread leaves the policy with
:func:`leave_realtime`): it has buffers, the wheels do not.  Never in lockstep: there the
chain busy-loops through the steps and SCHED_FIFO would starve the machine.
"""
from __future__ import annotations

import os
import resource
import sys

#: environment variable bringup sets on the chain's processes: the SCHED_FIFO priority
RT_VAR = 'DIFFBOT_RT_PRIORITY'
#: [s] the GIL switch interval of a process under SCHED_FIFO (Python's default 5 ms)
SWITCH_INTERVAL = 5e-4
#: Linux's CAP_SYS_NICE bit in /proc/self/status CapEff
_CAP_SYS_NICE = 23
_APPLIED: dict = {}  # {'taken': priority} once apply_from_env ran in this process


def permitted(priority: int) -> bool:
    """Whether this user may give a process SCHED_FIFO at ``priority`` (root with
    CAP_SYS_NICE, or an RLIMIT_RTPRIO of at least ``priority``: ``ulimit -r``)."""
    soft, _hard = resource.getrlimit(resource.RLIMIT_RTPRIO)
    if soft == resource.RLIM_INFINITY or soft >= priority:
        return True
    try:
        for line in open('/proc/self/status'):
            if line.startswith('CapEff:'):
                return bool(int(line.split()[1], 16) >> _CAP_SYS_NICE & 1)
    except OSError:
        pass
    return False


def refusal(priority: int) -> str:
    """The one-line warning of a priority this user may not take."""
    return (f'ros.rt_priority {priority}: SCHED_FIFO is not permitted for this user (needs '
            f'CAP_SYS_NICE or `ulimit -r` >= {priority}, e.g. "@robot - rtprio 98" in '
            '/etc/security/limits.conf); the control chain runs at normal priority')


def apply_from_env(environ=os.environ) -> int:
    """SCHED_FIFO at the priority in :data:`RT_VAR` for the calling thread (a node process's
    main thread, before ``rclpy.init``); returns the priority taken (0: none asked or not
    permitted, then one warning line on stderr)."""
    if 'taken' in _APPLIED:  # once per process (nodes/__init__.py, then main())
        return _APPLIED['taken']
    _APPLIED['taken'] = 0
    text = environ.get(RT_VAR, '').strip()
    if not text:
        return 0
    priority = int(text)
    if priority <= 0:
        return 0
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError):
        print(f'warning: {refusal(priority)}', file=sys.stderr)
        return 0
    # a SCHED_FIFO thread that waits for the GIL held by a normal thread (the composed
    # recorder's) waits until that thread's switch interval ends: 5 ms by default
    sys.setswitchinterval(SWITCH_INTERVAL)
    _APPLIED['taken'] = priority
    return priority


def leave_realtime() -> None:
    """The calling thread back to normal scheduling (the composed recorder's own thread,
    which inherited its creator's SCHED_FIFO)."""
    if os.sched_getscheduler(0) != os.SCHED_OTHER:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def chain_priority(cfg) -> int:
    """bringup: the SCHED_FIFO priority for the control chain's processes, from
    ``ros.rt_priority`` in realtime mode (0 in lockstep, and when this user may not take
    it: then one warning line on stderr)."""
    priority = cfg.ros.rt_priority
    if priority <= 0 or cfg.ros.mode != 'realtime':
        return 0
    if not permitted(priority):
        print(f'bringup: warning: {refusal(priority)}', file=sys.stderr)
        return 0
    return priority

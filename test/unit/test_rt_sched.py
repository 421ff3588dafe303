"""ros.rt_priority (nodes/rt_sched.py): SCHED_FIFO for the chain, inherited, left by the
recorder's thread, refused with one warning line for a user who may not take it, never in
lockstep.  Each check runs in a subprocess: a scheduling policy is the process's own."""
import os
import subprocess
import sys

import pytest

from diffbot_interception.core.params import load_config
from diffbot_interception.nodes import rt_sched

CHILD = r'''
import os, sys, threading
from diffbot_interception.nodes import rt_sched
taken = rt_sched.apply_from_env()
seen = {}
def worker():  # a thread created afterwards, as rclpy's and Fast DDS's are
    seen['inherited'] = os.sched_getscheduler(0) == os.SCHED_FIFO
    rt_sched.leave_realtime()
    seen['left'] = os.sched_getscheduler(0) == os.SCHED_OTHER
t = threading.Thread(target=worker); t.start(); t.join()
fifo = os.sched_getscheduler(0) == os.SCHED_FIFO
print(taken, fifo, os.sched_getparam(0).sched_priority, seen.get('inherited'), seen.get('left'),
      sys.getswitchinterval())
'''

DROP = r'''
import os, resource
resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
os.setgid(65534); os.setuid(65534)  # nobody: no CAP_SYS_NICE, no rtprio
from diffbot_interception.nodes import rt_sched
print(rt_sched.permitted(50), rt_sched.apply_from_env(), os.sched_getscheduler(0) == os.SCHED_OTHER)
'''


def child(code, priority):
    env = dict(os.environ, **{rt_sched.RT_VAR: str(priority)})
    return subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                          timeout=60)


@pytest.mark.skipif(not rt_sched.permitted(50), reason='this user may not take SCHED_FIFO')
def test_the_priority_is_taken_inherited_and_left_by_the_recorders_thread():
    out = child(CHILD, 50)
    assert out.returncode == 0, out.stderr
    taken, fifo, prio, inherited, left, switch = out.stdout.split()
    assert (taken, fifo, prio, inherited, left) == ('50', 'True', '50', 'True', 'True')
    assert float(switch) == rt_sched.SWITCH_INTERVAL
    assert out.stderr == ''


def test_no_priority_asked_leaves_normal_scheduling():
    out = child(CHILD, 0)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[:2] == ['0', 'False']
    assert float(out.stdout.split()[-1]) == 0.005  # Python's default, untouched


def _others_may_read(path) -> bool:
    """True when a user other than the owner may reach ``path`` (every directory above it
    searchable by others): a checkout under ``mktemp -d`` (mode 0700) is not."""
    from pathlib import Path
    return all(p.stat().st_mode & 0o001 for p in Path(path).resolve().parents)


@pytest.mark.skipif(os.geteuid() != 0, reason='dropping to nobody needs root')
@pytest.mark.skipif(not _others_may_read(rt_sched.__file__),
                    reason='the checkout is not readable by nobody (a directory above it is 0700, '
                           'e.g. mktemp -d): the child could not import the package')
def test_a_user_who_may_not_gets_one_warning_and_normal_scheduling():
    out = child(DROP, 50)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ['False', '0', 'True']
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and 'ros.rt_priority 50' in lines[0] and 'ulimit -r' in lines[0]


def test_bringup_gives_it_only_in_realtime():
    realtime = load_config(None, {'ros.mode': 'realtime', 'ros.rt_priority': 50})
    lockstep = load_config(None, {'ros.mode': 'lockstep', 'ros.rt_priority': 50})
    expected = 50 if rt_sched.permitted(50) else 0
    assert rt_sched.chain_priority(realtime) == expected
    assert rt_sched.chain_priority(lockstep) == 0  # the chain busy-loops there
    assert rt_sched.chain_priority(load_config(None, {'ros.mode': 'realtime'})) == 0


def test_a_priority_out_of_range_names_the_key():
    from diffbot_interception.core.params import ConfigError
    with pytest.raises(ConfigError, match=r'ros\.rt_priority.*\[0, 98\]'):
        load_config(None, {'ros.rt_priority': 99})

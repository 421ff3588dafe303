"""The graph harness (diffbot_interception.testing) leaves no process behind.

Process trees of plain Python processes show the mechanics (no DDS); one real bringup
shows it where it matters: bringup SIGKILLed, its nodes still stopped.  The leak check
and the per-test timeout are run on small test files by a real pytest subprocess with
this repository's pytest configuration.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from diffbot_interception.testing.graph import GraphProcess, gone, running, wait_until
from diffbot_interception.testing.rosgraph import run_bringup, start_bringup, wait_for_logs

REPO = Path(__file__).resolve().parents[2]

# A parent that starts three children and prints their PIDs: one in its process group,
# one that left it (a session of its own), one that ignores SIGINT.
TREE = '''
import signal, subprocess, sys, time
sleep = [sys.executable, '-c', 'import time; time.sleep(120)']
deaf = [sys.executable, '-c', 'import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); '
        'print("ready", flush=True); time.sleep(120)']
kids = [subprocess.Popen(sleep), subprocess.Popen(sleep, start_new_session=True),
        subprocess.Popen(deaf, stdout=subprocess.PIPE, text=True)]
kids[2].stdout.readline()  # its SIGINT handler is set
print(' '.join(str(k.pid) for k in kids), flush=True)
time.sleep(120)
'''


def _children_of_tree(proc):
    line = proc.stdout.readline()
    return [psutil.Process(int(pid)) for pid in line.split()]


def test_stop_ends_orphans_escaped_and_deaf_processes():
    with GraphProcess([sys.executable, '-c', TREE], 0, stdout=subprocess.PIPE, text=True) as proc:
        kids = _children_of_tree(proc)
        os.kill(proc.pid, signal.SIGKILL)  # as a teardown that kills only the main process
        proc.wait(timeout=10)
        time.sleep(0.2)
        assert all(running(k) for k in kids), 'the children should have outlived their parent'
        left = proc.stop(grace=0.5)
    assert {p.pid for p in left} == {k.pid for k in kids}
    assert gone(kids, timeout=1.0)


def test_stop_sends_sigint_first_and_reads_unread_pipes():
    body = ('import signal, sys, time\n'
            'signal.signal(signal.SIGINT, lambda *a: (print("bye", flush=True), sys.exit(3)))\n'
            'print("x" * 200000, flush=True)\n'  # more than a pipe holds: blocks, unread
            'time.sleep(120)\n')
    proc = GraphProcess([sys.executable, '-c', body], 0, stdout=subprocess.PIPE, text=True)
    time.sleep(0.5)
    t0 = time.monotonic()
    assert proc.stop(timeout=10) == []
    assert proc.returncode == 3 and time.monotonic() - t0 < 5  # exited on SIGINT, not killed
    # the handler's own print needs the full pipe read: without that it would block
    assert proc.drained[0].startswith('x' * 60000) and proc.drained[0].endswith('bye\n')


def test_graph_env_and_tag(tmp_path):
    # the child says when its script runs: once in the suite a SIGINT sent in the child's
    # first milliseconds went unanswered and the stop ended it with SIGKILL after its 15 s
    # (the interpreter's start-up; not a behaviour of the harness this test is about)
    ready = tmp_path / 'ready'
    proc = GraphProcess([sys.executable, '-c', 'import sys, time; open(sys.argv[1], "w").close();'
                         ' time.sleep(30)', str(ready)], 57)
    try:
        wait_until(ready.exists, 10, 'the child script')
        env = psutil.Process(proc.pid).environ()
        assert env['ROS_DOMAIN_ID'] == '57'
        assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
        assert env['DIFFBOT_GRAPH_TAG'] == proc.tag and 'ROS_LOCALHOST_ONLY' not in env
        assert os.getpgid(proc.pid) == proc.pid != os.getpgid(0)  # a session of its own
    finally:
        proc.stop()
    assert proc.returncode == -signal.SIGINT


@pytest.mark.timeout(120)
def test_sigkilled_bringup_leaves_no_node(tmp_path):
    """The nodes end by themselves once bringup is gone (PR_SET_PDEATHSIG, issue 10); the
    harness's stop leaves none either way."""
    out = tmp_path / 'run'
    with start_bringup(out, '--processes', '--duration', '60', '--no-record') as proc:
        wait_for_logs(out, ['plant'])
        wait_until(lambda: len(proc.nodes()) == 4, 20, 'four node processes')
        nodes = proc.nodes()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        proc.stop()
    assert gone(nodes.values(), timeout=0.5)


def _processes_mentioning(text):
    found = []
    for p in psutil.process_iter():
        try:
            if any(text in part for part in p.cmdline()) and running(p):
                found.append(p)
        except psutil.Error:
            continue
    return found


@pytest.mark.timeout(120)
def test_run_bringup_timeout_stops_the_whole_graph(tmp_path):
    """subprocess.run's timeout killed bringup alone; run_bringup stops the graph."""
    out = tmp_path / 'run'
    with pytest.raises(subprocess.TimeoutExpired) as info:
        run_bringup(out, '--duration', '60', '--no-record', timeout=6)
    assert 'bringup: ' in info.value.stdout  # what it printed is kept
    assert list((out / 'logs').glob('*.log')), 'no node was started within 6 s'
    assert not _processes_mentioning(str(out))  # the nodes' command lines name the run dir


INNER = '''
import subprocess, sys, time
from pathlib import Path

import pytest

from diffbot_interception.testing.graph import GraphProcess


def test_leaks_a_process():
    proc = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)'])
    Path('leaked.pid').write_text(str(proc.pid))


def test_cleans_up():
    subprocess.run([sys.executable, '-c', 'pass'], check=True)


@pytest.mark.timeout(2)
def test_hangs_with_a_graph_process():
    with GraphProcess([sys.executable, '-c', 'import time; time.sleep(120)'], 0) as proc:
        Path('hung.pid').write_text(str(proc.pid))
        time.sleep(60)
'''


def test_leak_check_and_timeout_fail_only_their_test(tmp_path):
    (tmp_path / 'test_inner.py').write_text(INNER)
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                           '-c', str(REPO / 'pyproject.toml'), '--rootdir', str(tmp_path),
                           'test_inner.py'], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out
    assert '1 failed, 2 passed, 1 error' in out, out
    assert 'test_leaks_a_process left 1 process(es) running (now ended)' in out
    assert 'Timeout' in out and time.monotonic() - t0 < 60
    for name in ('leaked.pid', 'hung.pid'):
        pid = int((tmp_path / name).read_text())
        assert not psutil.pid_exists(pid) or not running(psutil.Process(pid)), name

"""ros.rt_priority on a real graph: bringup --no-plant with config/real_robot.yaml (which
asks SCHED_FIFO 50) beside a stand-in driver; every thread of the chain's node processes runs
SCHED_FIFO 50, every thread of the recorder's process normal scheduling, read from /proc
while the graph runs; ``--set ros.rt_priority=0`` leaves the chain at normal scheduling.
No figure is timed here (bench_robot_loop measures what it buys)."""
import os

import psutil
import pytest

from diffbot_interception.core.params import default_config_path
from diffbot_interception.nodes import rt_sched
from diffbot_interception.testing.graph import node_log, start_bringup, wait_for_logs, wait_for_text
from diffbot_interception.testing.robotgraph import quiet_domain, start_standin, stop

pytestmark = pytest.mark.skipif(not rt_sched.permitted(50), reason='this user may not take SCHED_FIFO')
CHAIN = ('reference', 'error_transform', 'controller')


def policies(proc: psutil.Process) -> set:
    """{(policy, priority)} of every thread of ``proc``."""
    out = set()
    for tid in os.listdir(f'/proc/{proc.pid}/task'):
        try:
            out.add((os.sched_getscheduler(int(tid)), os.sched_getparam(int(tid)).sched_priority))
        except ProcessLookupError:  # a thread that ended meanwhile
            pass
    return out


@pytest.mark.parametrize('priority', [50, 0])
def test_the_chain_runs_sched_fifo_and_the_recorder_does_not(tmp_path, priority):
    domain = quiet_domain()
    driver = start_standin(tmp_path, domain)
    sets = [] if priority else ['--set', 'ros.rt_priority=0']
    try:
        with start_bringup(tmp_path / 'run', '--no-plant', '--config',
                           str(default_config_path('real_robot.yaml')), '--duration', '4',
                           '--no-figures', *sets, domain=domain) as bringup:
            wait_for_logs(tmp_path / 'run', (*CHAIN, 'recorder'))
            for name in CHAIN:  # running: past rclpy.init, its threads started
                wait_for_text(node_log(tmp_path / 'run', name), 'activate done', timeout=30)
            wait_for_text(node_log(tmp_path / 'run', 'recorder'), 'recording /odom', timeout=30)
            procs = bringup.nodes()
            seen = {name: policies(p) for name, p in procs.items()}
            out, err = bringup.communicate(timeout=60)
        assert bringup.returncode == 0, out + err
    finally:
        stop(*driver)
    fifo, normal = {(os.SCHED_FIFO, 50)}, {(os.SCHED_OTHER, 0)}
    for name in CHAIN:
        assert seen[name] == (fifo if priority else normal), (name, seen[name])
    assert seen['recorder'] == normal, seen['recorder']
    assert ('SCHED_FIFO 50 for reference, error_transform, controller' in out) == bool(priority), out

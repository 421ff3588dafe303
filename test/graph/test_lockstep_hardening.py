"""Reliability of bringup and the lockstep graph (issue 16 items 1-4): stalls and the
shutdown budget (re-sent steps: test_lockstep_resend.py, a reused run directory:
test_run_dir.py, which time nothing).

Real bringup processes over Fast DDS; bags read back with mcap_ros2.  In the serial group
(test/conftest.py SERIAL): the stall and stop figures are seconds of wall time.
"""
import math
import os
import re
import signal
import subprocess
import sys
import time

import psutil
import pytest
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages

from diffbot_interception.core.params import load_config
from diffbot_interception.launch.supervisor import RECORDER_GRACE
from diffbot_interception.testing.rosgraph import (
    Listener,
    bringup_cmd,
    gone,
    graph_env,
    next_domain,
    node_pids,
    start_bringup,
    wait_for_logs,
)
from diffbot_interception.testing.standin import LagDriver


def test_a_stalled_node_ends_the_run_naming_it(tmp_path):
    out = tmp_path / 'run'
    proc = start_bringup(out, '--processes', '--duration', '60', '--set',
                         'ros.lockstep_stall_timeout=2')
    children = {}
    try:
        wait_for_logs(out, ['plant'])
        plant_log = out / 'logs' / 'plant.log'
        deadline = time.monotonic() + 60
        while 'progress: t = 1.0' not in plant_log.read_text() and time.monotonic() < deadline:
            time.sleep(0.1)  # the graph is stepping
        children = node_pids(proc)
        children['error_transform'].suspend()  # alive but silent
        t_stop = time.monotonic()
        _, err = proc.communicate(timeout=30)
        took = time.monotonic() - t_stop
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in children.values():
            try:
                p.resume()
            except psutil.NoSuchProcess:
                pass
    assert proc.returncode == 1, err
    assert "node 'error_transform'" in err and 'ros.lockstep_stall_timeout' in err, err
    assert 'stopped' in err
    assert 2.0 <= took < 2.0 + 6.0, took
    assert gone(children.values(), timeout=1.0), 'a process outlived bringup'


def _burners(n):
    code = 'import time\nend = time.monotonic() + 120\nwhile time.monotonic() < end: pass'
    return [subprocess.Popen([sys.executable, '-c', code]) for _ in range(n)]


def _complete_bag(bag):
    """The bag reads without repair: a summary, and every message decodes."""
    with open(bag / 'bag_0.mcap', 'rb') as fh:
        assert make_reader(fh).get_summary() is not None, 'the bag was cut (no summary)'
    assert (bag / 'metadata.yaml').exists()
    return [m.ros_msg.twist for m in read_ros2_messages(str(bag / 'bag_0.mcap'), topics=['/cmd_vel'])]


@pytest.mark.parametrize('target', ['bringup', 'group'])
def test_stop_under_cpu_load_gives_the_recorder_the_time_it_needs(tmp_path, target):
    """SIGINT to bringup alone, or to its whole process group as a terminal's Ctrl-C,
    during a --no-plant run whose driver goes on publishing /odom, with four busy
    processes on the two cores: the recorder drains for as long as it may (2 s) and
    finalises the bag within its bounded budget; the controller's final zero is in it."""
    domain = next_domain()
    lis = Listener(domain)
    LagDriver(lis.node, pose=(6.0, 2.0, math.pi), v_max=8.0, w_max=20.0, a_max=50.0,
              alpha_max=400.0, tau=0.03, rate=100.0)
    out = tmp_path / 'run'
    proc = subprocess.Popen(bringup_cmd(out, domain, '--no-plant', '--duration', '60',
                                        '--startup-delay', '4', '--strategy', 'reference',
                                        '--set', 'scenario.dt_control=0.01'),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=graph_env(domain), stdin=subprocess.DEVNULL, start_new_session=True)
    burners, children = [], {}
    try:
        end = time.monotonic() + 60
        while not (out / 'params.yaml').exists() and time.monotonic() < end:
            lis.spin_for(0.1)
        lis.spin_for(load_config(out / 'params.yaml').ros.start_time + 1.5 - time.time())
        children = node_pids(proc)
        burners = _burners(4)
        lis.spin_for(1.0)
        t_sig = time.monotonic()
        if target == 'group':
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
        assert lis.spin_for(60.0, until=lambda: proc.poll() is not None), \
            'bringup did not end after SIGINT'  # the driver goes on
        stdout, err = proc.communicate(timeout=30)
        took = time.monotonic() - t_sig
    finally:
        for b in burners:
            b.kill()
            b.wait()
        if proc.poll() is None:
            proc.kill()
        lis.close()
    assert proc.returncode == 130, err
    assert gone(children.values(), timeout=1.0)
    assert 'killed' not in err, err
    twists = _complete_bag(out / 'bag')
    assert twists[-1].linear.x == 0.0 and twists[-1].angular.z == 0.0, 'the final zero is missing'
    match = re.search(r'recorder finalised the bag in ([0-9.]+) s', stdout)
    assert match, stdout
    recorder = float(match.group(1))
    print(f'stop under load ({target}): recorder {recorder:.2f} s, {took:.2f} s to exit')
    # finalised, not killed, inside its bounded budget (its drain is capped at 0.5 s)
    assert 0.0 < recorder < RECORDER_GRACE

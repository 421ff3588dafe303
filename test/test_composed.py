"""bringup --composed (the default) and --processes: the supervisor's guarantees in both.

Real graphs over Fast DDS.  Faults are injected into the real nodes by a
``sitecustomize`` on the graph's PYTHONPATH (every process of the graph loads it),
which patches the control law (a core function the controller node calls each step)
to raise, or to exit, at a given call; the graph, the supervisor and the composed
runner are the shipped ones.  Bags are read back with
mcap_ros2.
"""
import os
import re
import signal
import sys
import time

import pytest
from mcap_ros2.reader import read_ros2_messages

from rosgraph import gone, run_bringup, start_bringup, wait_for_text, wait_until

pytestmark = pytest.mark.timeout(150)
MODES = ('--composed', '--processes')
FAULT = '''
import importlib, os
spec = os.environ.get('DIFFBOT_TEST_FAULT')
if spec:
    where, action, after = spec.split(':')
    module, name = where.rsplit('.', 1)
    owner = importlib.import_module(module)
    original, calls = getattr(owner, name), [0]
    def patched(*args, **kwargs):
        calls[0] += 1
        if calls[0] == int(after):
            if action == 'raise':
                raise RuntimeError('injected fault')
            raise SystemExit(0)
        return original(*args, **kwargs)
    setattr(owner, name, patched)
'''
# a core function, patched before any node module binds it (a node process runs its
# module as __main__, a class patched in the imported module would not be the one run)
CONTROL = 'diffbot_interception.core.controllers.control'


def fault_env(tmp_path, spec):
    """Environment whose Python processes patch the function ``module.name`` (``spec``)."""
    site = tmp_path / 'site'
    site.mkdir(exist_ok=True)
    (site / 'sitecustomize.py').write_text(FAULT)
    return dict(os.environ, PYTHONPATH=f'{site}{os.pathsep}{os.environ.get("PYTHONPATH", "")}',
                DIFFBOT_TEST_FAULT=spec)


def bag_messages(out, topic):
    return [m.ros_msg for m in read_ros2_messages(str(out / 'bag' / 'bag_0.mcap'), topics=[topic])]


def published(out) -> dict:
    """{topic: count} from the nodes' 'published:' log lines (either mode's logs)."""
    counts = {}
    for log in (out / 'logs').glob('*.log'):
        for m in re.finditer(r'published: (.*)$', log.read_text(), re.M):
            for item in filter(None, (s.strip() for s in m.group(1).split(','))):
                topic, _, n = item.partition('=')
                counts['/' + topic] = int(n)
    return counts


@pytest.mark.parametrize('mode', MODES)
@pytest.mark.parametrize('action', ('raise', 'exit'))
def test_a_failing_node_ends_the_run_naming_it(tmp_path, mode, action):
    """An exception in one node's callback, or a node that exits, ends the run: exit 1,
    the node named; the bag is still finalised and nothing is left running."""
    out = tmp_path / 'run'
    t0 = time.monotonic()
    proc = run_bringup(out, mode, '--duration', '30', timeout=90,
                       env=fault_env(tmp_path, f'{CONTROL}:{action}:300'))
    assert proc.returncode == 1, proc.stderr + proc.stdout
    assert "'controller'" in proc.stderr, proc.stderr
    if action == 'raise':
        assert 'injected fault' in ''.join(p.read_text() for p in (out / 'logs').glob('*.log'))
    assert time.monotonic() - t0 < 60
    assert (out / 'bag' / 'metadata.yaml').exists(), 'the recorder did not finalise the bag'
    cmds = bag_messages(out, '/cmd_vel')
    assert len(cmds) >= 290, len(cmds)


def test_composed_sigterm_final_zero_and_complete_bag(tmp_path):
    """SIGTERM to bringup: exit 130, the controller's final zero is the last /cmd_vel in
    the bag, every message the nodes published is in it, no process is left."""
    out = tmp_path / 'run'
    with start_bringup(out, '--composed', '--duration', '60') as proc:
        text = wait_for_text(out / 'logs' / 'composed.log', 'progress: t = 1.0', timeout=60)
        assert 'Traceback' not in text
        members = proc.members()
        assert len(proc.nodes()) == 1 and 'composed' in proc.nodes()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=20)
        assert proc.returncode == 130, err
        assert gone(members, timeout=1.0)
    last = bag_messages(out, '/cmd_vel')[-1]
    assert (last.twist.linear.x, last.twist.angular.z) == (0.0, 0.0)
    sent = published(out)
    recorded = {t: len(bag_messages(out, t)) for t in sent}
    assert sent and recorded == sent


def test_a_busy_composed_graph_keeps_beating_for_the_stall_watch(tmp_path):
    """A lockstep chain in one process never lets the executor idle; its progress must
    still reach the stall watch, or a long run is ended as stalled (the 60-minute soak was,
    after 20 s of wall time). Here the watch's budget is 1 s past its 10 s start grace and
    the run lasts about twice that."""
    out = tmp_path / 'run'
    proc = run_bringup(out, '--composed', '--no-record', '--no-figures', '--duration', '400',
                       '--set', 'scenario.dt_control=0.01', 'ros.lockstep_stall_timeout=1',
                       timeout=240)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert 'no lockstep progress' not in proc.stderr
    wall = re.search(r'graph ([0-9.]+) s', proc.stdout)
    assert wall and float(wall.group(1)) > 12.0, proc.stdout  # longer than grace + budget


def test_killed_composed_process_stops_the_run_naming_its_nodes(tmp_path):
    out = tmp_path / 'run'
    with start_bringup(out, '--duration', '60') as proc:
        wait_for_text(out / 'logs' / 'composed.log', 'progress: t = 1.0', timeout=60)
        child = proc.nodes()['composed']
        child.kill()
        _, err = proc.communicate(timeout=10)
        assert proc.returncode == 1, err
        assert 'composed process (recorder, reference, error_transform, controller, plant)' in err
        assert 'code -9' in err


def test_composed_runner_honours_namespace_and_remaps(tmp_path):
    """The composed process takes the ROS arguments every node process takes."""
    from diffbot_interception.core.params import dump_config, load_config
    from rosgraph import GraphProcess, next_domain
    params = tmp_path / 'params.yaml'
    dump_config(load_config(None, {'scenario.duration': 0.3, 'ros.wait_for_subscribers': 1,
                                   'ros.mode': 'lockstep'}), params)
    args = [sys.executable, '-m', 'diffbot_interception.nodes.composed', '--record',
            str(tmp_path / 'bag'), '--sim-time', '--ros-args', '--params-file', str(params),
            '-r', '__ns:=/robot1', '-r', 'tracking_error:=posture_error']
    with GraphProcess(args, next_domain(), log=tmp_path / 'composed.log') as proc:
        wait_until(lambda: proc.poll() is not None, 60, 'the composed graph to finish')
    assert proc.returncode == 0, (tmp_path / 'composed.log').read_text()
    topics = {m.channel.topic for m in read_ros2_messages(str(tmp_path / 'bag' / 'bag_0.mcap'))}
    assert {'/robot1/odom', '/robot1/cmd_vel', '/robot1/posture_error', '/robot1/clock'} <= topics
    assert not any(t.endswith('tracking_error') for t in topics)
    odom = [m for m in read_ros2_messages(str(tmp_path / 'bag' / 'bag_0.mcap'),
                                          topics=['/robot1/odom'])]
    assert len(odom) == 301  # every step of 0.3 s at 1 kHz, t = 0 included


def test_composed_runner_refuses_an_unknown_node(tmp_path):
    import subprocess
    proc = subprocess.run([sys.executable, '-m', 'diffbot_interception.nodes.composed',
                           '--nodes', 'plant,planner'], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "unknown node 'planner'" in proc.stderr and 'Traceback' not in proc.stderr

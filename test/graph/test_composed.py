"""bringup --composed (the default) and --processes: the supervisor's guarantees in both.

Real graphs over Fast DDS.  Faults are injected into the real nodes by a
``sitecustomize`` on the graph's PYTHONPATH (every process of the graph loads it),
which patches the control law (a core function the controller node calls each step)
to raise, or to exit, at a given call; the graph, the supervisor and the composed
runner are the shipped ones.  Bags are read back with
mcap_ros2.  In conftest's SERIAL group (seconds to stop, beats); the composed runner's
arguments (namespace, remaps, an unknown node), which time nothing, are in
test_composed_runner.py.
"""
import os
import re
import signal
import sys
import time

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages

from diffbot_interception.testing.rosgraph import gone, run_bringup, start_bringup, wait_for_text

pytestmark = pytest.mark.timeout(150)
MODES = ('--composed', '--processes')
JUDGE = 6.0  # [s] of the busy chain's stepping watched for beats (the check needs > 2)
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


@pytest.mark.parametrize('mode', ('lockstep', 'realtime'))
def test_composed_sigterm_final_zero_and_complete_bag(tmp_path, mode):
    """SIGTERM to bringup: exit 130, the controller's final zero is the last /cmd_vel in
    the bag, no process is left, and the bag holds what the nodes published: in lockstep
    (the recorder on the chain's one executor; step 0 waits for its subscriptions) every
    message; in realtime (the recorder on a thread and executor of its own, nodes/side_spin.py)
    the graph does not wait for the recorder, which misses what was sent before it subscribed
    (a few of the first), but nothing after: no gap in any publisher's sequence numbers."""
    out = tmp_path / 'run'
    with start_bringup(out, '--composed', '--mode', mode, '--duration', '60',
                       *(('--startup-delay', '4') if mode == 'realtime' else ())) as proc:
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
    if mode == 'lockstep':
        assert sent and recorded == sent
        return
    log = (out / 'logs' / 'composed.log').read_text()
    assert 'missed' not in log, log
    for topic, n in sent.items():  # the first 20 ms at the 1 kHz plant: start-up, not loss
        assert n - max(25, n // 50) <= recorded[topic] <= n, (topic, recorded[topic], n)


def test_a_busy_composed_graph_keeps_beating_for_the_stall_watch(tmp_path):
    """A lockstep chain in one process never lets the executor idle; each node's progress
    must still reach bringup's stall watch while it steps (before the fix the beats stopped
    for as long as the chain ran: the 60-minute soak was ended as stalled after 20 s).
    JUDGE s of stepping are watched, then SIGINT ends the still-busy chain (exit 0, as a
    signal's end is: the plant halted although the executor never idles); the whole 30,000
    steps took 15-19 s here without judging more than those first seconds."""
    import json

    from diffbot_interception.contract import ENV
    from diffbot_interception.core.params import dump_config, load_config
    from diffbot_interception.testing.rosgraph import GraphProcess, next_domain
    params, beats = tmp_path / 'params.yaml', tmp_path / 'progress'
    beats.mkdir()
    # 30,000 steps: a few seconds of stepping even at 5,000 steps/s (12,000 ran in under 2 s)
    dump_config(load_config(None, {'scenario.duration': 300.0, 'scenario.dt_control': 0.01,
                                   'ros.mode': 'lockstep'}), params)
    args = [sys.executable, '-m', 'diffbot_interception.nodes.composed', '--sim-time',
            '--ros-args', '--params-file', str(params)]
    seen = []  # (wall s, plant's beat, plant's /odom stamp [ns])
    signalled = None  # wall s of the SIGINT, once JUDGE s of stepping were seen
    with GraphProcess(args, next_domain(), log=tmp_path / 'composed.log',
                      env=dict(os.environ, **{ENV: str(beats)})) as proc:
        while proc.poll() is None:
            try:
                info = json.loads((beats / 'plant.json').read_text())
                seen.append((time.monotonic(), info['beat'], info['stamps'].get('odom')))
            except (OSError, ValueError):
                pass
            stepped = [t for t, _, odom in seen if odom]
            if stepped and stepped[-1] - stepped[0] > JUDGE and signalled is None:
                proc.send_signal(signal.SIGINT)  # judged: stop the chain while it is busy
                signalled = time.monotonic()
            time.sleep(0.05)
    log = (tmp_path / 'composed.log').read_text()
    assert proc.returncode == 0, log
    stepping = [(t, b) for t, b, odom in seen if odom]
    assert stepping, 'no progress written while the plant stepped'
    assert stepping[-1][0] - stepping[0][0] > 2.0, 'the run was too short to judge'
    if signalled is not None:  # the busy chain heard the signal and ended promptly
        assert 'stopped by signal' in log and time.monotonic() - signalled < 10.0, log
    changes = [t for (t, b), (_, b0) in zip(stepping[1:], stepping) if b != b0]
    gaps = np.diff([stepping[0][0], *changes, stepping[-1][0]])
    assert gaps.max() < 1.0, f'no beat for {gaps.max():.2f} s while the plant stepped'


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

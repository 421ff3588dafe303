"""The node graph as separate processes over Fast DDS, started by bringup: realtime
convergence, a killed node, SIGINT (seconds of wall time: in conftest's SERIAL group).

Each test runs a real graph in a ROS domain of its own (see rosgraph.py); bags are
read back with mcap_ros2 (an independent decoder) where the data matter.  The lockstep
runs and the refused parameters (nothing timed) are in test_graph_lockstep.py.
"""
import json
import signal
import time

import pytest

from diffbot_interception.core.metrics import run_metrics
from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.testing.rosgraph import (
    gone,
    run_bringup,
    start_bringup,
    wait_for_logs,
    wait_for_text,
    wait_until,
)

# each test runs a real graph: seconds alone, several times that on a loaded 2-core machine
pytestmark = pytest.mark.timeout(150)
#: [s] bringup's --startup-delay of the realtime run: its composed process has every node up
#: about 2 s after bringup starts on this 2-core machine (bringup's default, 6, waits longer)
STARTUP_DELAY = '4'


def test_realtime_graph_converges(tmp_path):
    """Wall-clock timers everywhere; FOSMC with the paper's gains needs a fast loop (at
    100 Hz it chatters even offline), so this runs the controller at 200 Hz."""
    out = tmp_path / 'rt'
    proc = run_bringup(out, '--mode', 'realtime', '--duration', '3', '--strategy', 'reference',
                       '--startup-delay', STARTUP_DELAY, '--set', 'scenario.dt_control=0.005',
                       'perturbation.enabled=false')
    assert proc.returncode == 0, proc.stderr + proc.stdout
    run = json.loads((out / 'metrics.json').read_text())['runs'][0]
    assert run['mode'] == 'realtime'
    cfg = load_config(out / 'params.yaml')
    sim = simulate(cfg)
    offline = run_metrics(sim.t, sim.err[0], sim.theta_e_pose[0], sim.cmd[0], cfg)
    # J over the offline J: 1.29 on a quiet machine, 1.34-1.72 beside one busy core, 2.51 in
    # a CI run (the 200 Hz loop's jitter feeds FOSMC's chatter); a loop that does not converge
    # is orders above (line_of_sight on this circle: 36 against 0.005)
    assert run['J_itse_own'] < 3.0 * offline['J_itse_own'], (run['J_itse_own'], offline['J_itse_own'])
    assert run['T_c'] is not None and run['T_c'] < 1.5


def test_killed_node_stops_the_run(tmp_path):
    """README: a node that exits early stops the run, bringup exits 1 naming it."""
    out = tmp_path / 'run'
    with start_bringup(out, '--processes', '--duration', '60') as proc:
        wait_for_logs(out, ['plant'])
        wait_for_text(out / 'logs' / 'plant.log', 'progress: t = ', timeout=60)  # stepping
        children = proc.nodes()
        assert {'controller', 'plant', 'recorder'} <= set(children)
        children['controller'].kill()
        t0 = time.monotonic()
        _, err = proc.communicate(timeout=10)
        assert time.monotonic() - t0 < 3.5
        assert proc.returncode == 1, err
        assert "node 'controller' exited" in err
        assert gone(children.values())


def test_sigint_leaves_no_process(tmp_path):
    """README: Ctrl-C or SIGINT stops everything cleanly, exit code 130."""
    out = tmp_path / 'run'
    with start_bringup(out, '--processes', '--duration', '60') as proc:
        wait_for_logs(out, ['plant'])
        wait_for_text(out / 'logs' / 'plant.log', 'progress: t = ', timeout=60)  # stepping
        wait_until(lambda: len(proc.nodes()) == 5, 30, 'the five processes of the graph')
        children = proc.nodes()
        assert len(children) == 5
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=15)
        assert proc.returncode == 130, err
        assert gone(children.values(), timeout=1.0)
        assert (out / 'bag' / 'metadata.yaml').exists()  # the recorder finalised the bag

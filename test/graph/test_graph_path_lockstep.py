"""Issue 11 end to end, lockstep: a planner's rounded rectangle, latched before the graph
starts, tracked by the paper's graph (as processes) and equal to the simulator.

Was in test_graph_path.py (conftest's SERIAL group), whose planner, shapes and readers it
uses; here in the parallel pass: the path is latched before step 0 and lockstep results do
not depend on how fast the machine is (every time below is scenario time).
"""
import json
import math

import numpy as np
import pytest
from test_graph_path import PATH_SET, at_robot, distance_to, odom_of, planner

from diffbot_interception.core.params import load_config
from diffbot_interception.core.paths.timed import rounded_rectangle
from diffbot_interception.core.reference import build_reference
from diffbot_interception.core.simulate import simulate
from diffbot_interception.core.trajectories import goal_step, reference_end
from diffbot_interception.testing.rosgraph import next_domain, run_bringup


@pytest.fixture(scope='module')
def rectangle_run(tmp_path_factory):
    """The rounded rectangle (2 m x 1 m, quarter arcs of 0.3 m) latched before the graph starts."""
    tmp = tmp_path_factory.mktemp('rect')
    pts = at_robot(rounded_rectangle(2.0, 1.0, 0.3, 400))
    domain = next_domain()
    with planner(tmp, domain, [{'at': None, 'points': pts.tolist()}]):
        proc = run_bringup(tmp / 'run', *PATH_SET, '--duration', '30', domain=domain, timeout=300)
    return tmp / 'run', proc, pts


def test_planner_path_is_tracked_and_the_run_ends_at_its_end(rectangle_run):
    out, proc, pts = rectangle_run
    assert proc.returncode == 0, proc.stderr + proc.stdout
    t, odom = odom_of(out / 'bag')
    assert t[-1] < 20.0, 'the run did not end at the goal'  # the path takes ~10 s, duration 30
    shape = at_robot(rounded_rectangle(2.0, 1.0, 0.3, 40_000))  # the true shape, 0.15 mm apart
    d = distance_to(shape, odom[::10, :2])
    late = t[::10] >= 2.0
    assert d[late].max() < 0.05, f'{d[late].max():.3f} m from the path after 2 s'
    assert math.hypot(*(odom[-1, :2] - pts[-1])) < 0.10
    run = json.loads((out / 'metrics.json').read_text())['runs'][0]
    assert run['goal']['reached'] and run['path_error']['max'] < 0.05
    assert 'waits for a nav_msgs/Path' in proc.stdout


def test_lockstep_on_a_path_equals_the_simulator(rectangle_run, tmp_path):
    """The same points from a file offline: every state of every step to 1e-9, and the same
    last step (the plant ends the run where the simulator's goal check does)."""
    out, proc, pts = rectangle_run
    assert proc.returncode == 0, proc.stderr + proc.stdout
    csv = tmp_path / 'points.csv'
    np.savetxt(csv, pts, delimiter=',', header='x,y', comments='', fmt='%.17g')
    cfg = load_config(out / 'params.yaml', {'path.file': str(csv)})
    sim = simulate(cfg)
    end = reference_end(build_reference(cfg).tp)
    last = goal_step(end, sim.t, sim.state[0, :, :2], cfg.path.goal_tolerance)
    t, odom = odom_of(out / 'bag')
    steps = np.rint(t / cfg.scenario.dt_control).astype(int)
    assert list(steps) == list(range(last + 1)), 'steps missing, or another end'
    state = sim.state[0, :last + 1]
    diff = np.abs(odom - state)
    diff[:, 2] = np.abs((odom[:, 2] - state[:, 2] + np.pi) % (2 * np.pi) - np.pi)
    assert diff.max() < 1e-9, f'max deviation {diff.max():.3g} at step {diff.max(1).argmax()}'

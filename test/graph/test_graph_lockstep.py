"""The lockstep node graph, composed and as separate processes over Fast DDS, started by
bringup: equal to the offline simulator, its report equal to the offline metrics, the
command types; bad parameters stop bringup before any node.

Each test runs a real graph in a ROS domain of its own (see rosgraph.py); bags are read
back with mcap_ros2 (an independent decoder).  Not in conftest's SERIAL group: nothing here
is a wall-time figure, and lockstep results do not depend on how fast the machine is (T_c
is scenario time).  Was in test_graph.py.
"""
import json
import math

import pytest
from mcap_ros2.reader import read_ros2_messages

from diffbot_interception.core.metrics import run_metrics
from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.testing.bags import assert_bag_odometry_is
from diffbot_interception.testing.rosgraph import run_bringup

# each test runs a real graph: seconds alone, several times that on a loaded 2-core machine
pytestmark = pytest.mark.timeout(150)


@pytest.fixture(scope='module', params=['--composed', '--processes'])
def lockstep_run(tmp_path_factory, request):
    """The same lockstep run composed (one process, the default) and as processes."""
    out = tmp_path_factory.mktemp('lockstep') / 'run'
    proc = run_bringup(out, request.param, '--duration', '2.5', '--strategy', 'reference')
    assert proc.returncode == 0, proc.stderr + proc.stdout
    return out, proc


def test_lockstep_graph_equals_offline_simulator(lockstep_run):
    out, _ = lockstep_run
    cfg = load_config(out / 'params.yaml')
    sim = simulate(cfg)
    assert_bag_odometry_is(out / 'bag', sim.state[0], cfg.scenario.dt_control)
    assert sim.guard_activations[0] > 0  # the scenario crosses the FOSMC singularity


def test_report_of_lockstep_bag_equals_offline_metrics(lockstep_run):
    out, proc = lockstep_run
    cfg = load_config(out / 'params.yaml')
    sim = simulate(cfg)
    offline = run_metrics(sim.t, sim.err[0], sim.theta_e_pose[0], sim.cmd[0], cfg,
                          sim.guard_activations[0])
    graph = json.loads((out / 'metrics.json').read_text())['runs'][0]
    for key in ('J_itse_own', 'J_itse_pose', 'T_c', 'guard_activations'):
        assert graph[key] == pytest.approx(offline[key], rel=1e-9, abs=1e-12), key
    assert graph['control_effort']['w_total_variation'] == pytest.approx(
        offline['control_effort']['w_total_variation'], rel=1e-9)
    assert 'J_own' in proc.stdout and str(out) in proc.stdout  # the table was printed
    assert (out / 'figures' / 'fig6_xy.png').stat().st_size > 1000


def test_bad_params_stop_bringup_before_any_node(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    fosmc: {phi: -1.0}\n')
    out = tmp_path / 'run'
    proc = run_bringup(out, '--config', str(bad), timeout=60)
    assert proc.returncode == 2
    assert "'fosmc.phi'" in proc.stderr and 'Traceback' not in proc.stderr
    assert not (out / 'logs').exists()  # nothing was started


def test_cmd_vel_as_plain_twist(tmp_path):
    out = tmp_path / 'run'
    proc = run_bringup(out, '--duration', '1', '--set', 'ros.cmd_vel_stamped=false')
    assert proc.returncode == 0, proc.stderr + proc.stdout
    types = {m.channel.topic: m.schema.name for m in
             read_ros2_messages(str(out / 'bag' / 'bag_0.mcap'), topics=['/cmd_vel'])}
    assert types == {'/cmd_vel': 'geometry_msgs/msg/Twist'}
    run = json.loads((out / 'metrics.json').read_text())['runs'][0]
    assert run['T_c'] is not None and run['T_c'] < 1.0


def test_stamped_cmd_vel_is_the_default(lockstep_run):
    out, _ = lockstep_run
    msgs = list(read_ros2_messages(str(out / 'bag' / 'bag_0.mcap'), topics=['/cmd_vel']))
    assert msgs and msgs[0].schema.name == 'geometry_msgs/msg/TwistStamped'
    assert all(math.isfinite(m.ros_msg.twist.linear.x) for m in msgs)

"""Fault injection that times nothing: bad params (a node refuses to start naming the key),
an unwritable bag path, singular scenarios, command limits on the FOSMC spikes.

Real processes over Fast DDS, lockstep where a graph runs (its result does not depend on
how fast the machine is): not in conftest's SERIAL group.  Was in test_faults.py.
"""
import math
import subprocess
import sys

import pytest
import yaml

from diffbot_interception.core.params import dump_config, load_config
from diffbot_interception.testing.rosgraph import graph_env, next_domain

# real processes over DDS: seconds alone, several times that on a loaded 2-core machine
pytestmark = pytest.mark.timeout(150)


def test_node_refuses_bad_params_at_start(tmp_path):
    """The command line path: a params file, exit 2 with one message naming the key."""
    params = tmp_path / 'bad.yaml'
    params.write_text('/**:\n  ros__parameters:\n    fosmc: {typo_gain: 3.0}\n')
    proc = subprocess.run([sys.executable, '-m', 'diffbot_interception.nodes.controller_node',
                           '--ros-args', '--params-file', str(params)], capture_output=True,
                          text=True, timeout=60, env=graph_env(next_domain()))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'fosmc.typo_gain' in proc.stderr and 'Traceback' not in proc.stderr


@pytest.mark.parametrize('key, value', [
    ('fosmc.phi', -1.0),
    ('fosmc.typo_gain', 3.0),
    ('strategy.name', 'pursuit'),
    ('fosmc.gains.reference', [1.0]),
])
def test_node_refuses_bad_params_in_process(key, value):
    """What rclpy hands a node from a params file (its parameter overrides), in process:
    the node refuses to start, naming the key (the loader's checks: test_params.py)."""
    import rclpy
    from rclpy.parameter import Parameter

    from diffbot_interception.core.params import ConfigError
    from diffbot_interception.nodes.controller_node import ControllerNode
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain())
    try:
        with pytest.raises(ConfigError) as info:
            ControllerNode(context=context, parameter_overrides=[Parameter(key, value=value)])
        assert key in str(info.value) and '\n' not in str(info.value), str(info.value)
    finally:
        rclpy.try_shutdown(context=context)


def test_params_file_the_nodes_read_is_what_the_loader_reads(tmp_path):
    cfg = load_config(None, {'fosmc.gains.interception': [1.5, 2.5], 'limits.v_max': 2.0})
    path = tmp_path / 'p.yaml'
    dump_config(cfg, path)
    tree = yaml.safe_load(path.read_text())
    assert list(tree) == ['/**'] and 'ros__parameters' in tree['/**']
    assert load_config(path).fosmc.gains_interception == (1.5, 2.5)


def test_unwritable_bag_path_keeps_the_control_loop_going(tmp_path):
    from diffbot_interception.testing.rosgraph import run_bringup
    out = tmp_path / 'run'
    out.mkdir()
    (out / 'bag').write_text('not a directory')
    proc = run_bringup(out, '--duration', '1.5')
    assert proc.returncode == 1  # the run went on, but there is no bag to report on
    assert 'report' in proc.stderr
    logs = ''.join(p.read_text() for p in (out / 'logs').glob('*.log'))  # composed: one log
    assert 'wheel_states=1500' in logs, logs  # every one of the 1500 steps was integrated
    assert f'cannot write bag {out / "bag"}' in logs and 'Traceback' not in logs


def test_singular_scenarios_give_finite_commands_and_count_guards(tmp_path):
    import json

    from diffbot_interception.core.simulate import simulate
    from diffbot_interception.testing.rosgraph import run_bringup
    # FOSMC with Table 2's lambdas crosses x_e = -lambda3/lambda2 near t = 0.13 s
    cfg = load_config(None, {'strategy.name': 'reference'})
    sim = simulate(cfg)
    x_e = sim.err[0, :, 0]
    assert (x_e < -1 / 6).any() and (x_e > -1 / 6).any()
    assert sim.guard_activations[0] > 0 and sim.nonfinite[0] == 0
    assert math.isfinite(sim.cmd.max())
    # HPTC with t_p inside the run: x_e passes 0 while (25)-(26) act, then t passes t_p
    out = tmp_path / 'hptc'
    proc = run_bringup(out, '--duration', '1.5', '--controller', 'hptc', '--strategy', 'reference',
                       '--set', 'hptc.t_p=1.0')
    assert proc.returncode == 0, proc.stderr
    run = json.loads((out / 'metrics.json').read_text())['runs'][0]
    assert run['guard_activations'] > 0 and run['nonfinite_commands'] == 0
    assert math.isfinite(run['control_effort']['w_peak'])
    hsim = simulate(load_config(out / 'params.yaml'))
    assert run['guard_activations'] == hsim.guard_activations[0]


def test_command_limits_clip_the_fosmc_singular_spikes(tmp_path):
    from mcap_ros2.reader import read_ros2_messages

    from diffbot_interception.core.simulate import simulate
    from diffbot_interception.testing.rosgraph import run_bringup
    limits = {'limits.v_max': 6.0, 'limits.w_max': 20.0, 'limits.a_max': 400.0,
              'limits.alpha_max': 4000.0}
    free = simulate(load_config(None, {'strategy.name': 'reference', 'scenario.duration': 1.0}))
    assert abs(free.cmd[0, :, 1]).max() > 100  # the paper's lambdas: singular spikes
    cfg = load_config(None, {'strategy.name': 'reference', 'scenario.duration': 1.0, **limits})
    sim = simulate(cfg)
    cmd = sim.cmd[0]
    assert abs(cmd[:, 0]).max() <= 6.0 and abs(cmd[:, 1]).max() <= 20.0
    assert (abs(cmd[1:, 0] - cmd[:-1, 0]) <= 400.0 * 1e-3 + 1e-12).all()
    assert (abs(cmd[1:, 1] - cmd[:-1, 1]) <= 4000.0 * 1e-3 + 1e-9).all()
    out = tmp_path / 'run'
    proc = run_bringup(out, '--duration', '1', '--strategy', 'reference', '--set',
                       *[f'{k}={v}' for k, v in limits.items()])
    assert proc.returncode == 0, proc.stderr
    sent = [m.ros_msg.twist for m in read_ros2_messages(str(out / 'bag' / 'bag_0.mcap'),
                                                        topics=['/cmd_vel'])]
    assert max(abs(t.linear.x) for t in sent) <= 6.0
    assert max(abs(t.angular.z) for t in sent) <= 20.0

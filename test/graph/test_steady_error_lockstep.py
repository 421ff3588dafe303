"""The steady-error term in the ROS graph equals the offline simulator's (issue 22 item 3).

A driver achieving 1.5 x each command (the controller not told), the term on: lockstep
(separate processes over Fast DDS, the bag read back with mcap_ros2) gives every odometry
of the simulator to 1e-9, so the node and the simulator run one pipeline, law -> term ->
gain compensation -> envelope.
"""
import numpy as np

from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.testing.bags import assert_bag_odometry_is
from diffbot_interception.testing.rosgraph import run_bringup

SETS = ('plant.model=velocity_lag', 'plant.tau_v=0.1', 'plant.tau_w=0.1', 'plant.k_v=1.5',
        'plant.k_w=1.5', 'controller.ki_v=2.0', 'controller.ki_w=4.0', 'scenario.v_d=0.3',
        'scenario.w_d=0.6', 'scenario.dt_control=0.02', 'scenario.dt_plant=0.002',
        'perturbation.enabled=false', 'limits.v_max=1.0', 'limits.w_max=3.0')


def test_lockstep_runs_the_steady_error_term_as_the_simulator_does(tmp_path):
    out = tmp_path / 'run'
    proc = run_bringup(out, '--duration', '3', '--no-figures', '--set', *SETS)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    cfg = load_config(out / 'params.yaml')
    sim = simulate(cfg)
    off = simulate(cfg.replace(**{'controller.ki_v': 0.0, 'controller.ki_w': 0.0}))
    assert np.abs(off.cmd[0] - sim.cmd[0]).max() > 1e-3, 'the term never acted: nothing compared'
    assert_bag_odometry_is(out / 'bag', sim.odom[0], cfg.scenario.dt_control, 'deviates by')

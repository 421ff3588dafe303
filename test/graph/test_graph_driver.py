"""The realistic driver in the ROS graph: velocity_lag with delays, noisy held odometry.

A real bringup (separate processes over Fast DDS, lockstep) must still reproduce the
offline simulator to 1e-9 on every state at every step, with every new model enabled.
The bag is read back with mcap_ros2 (an independent decoder).
"""
import numpy as np

from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.testing.bags import assert_bag_odometry_is
from diffbot_interception.testing.rosgraph import run_bringup

REALISTIC = ('plant.model=velocity_lag', 'plant.tau_v=0.05', 'plant.tau_w=0.03',
             'plant.delay=0.003', 'plant.v_max=6.0', 'plant.a_max=30.0', 'plant.alpha_max=60.0',
             'sensing.control_delay=2', 'sensing.noise_xy=0.01', 'sensing.noise_theta=0.01',
             'sensing.seed=5', 'sensing.odom_every=3',
             'scenario.dt_control=0.002', 'scenario.dt_plant=0.001')


def test_lockstep_graph_equals_offline_simulator_with_the_realistic_driver(tmp_path):
    out = tmp_path / 'run'
    proc = run_bringup(out, '--duration', '1.5', '--strategy', 'reference', '--set', *REALISTIC)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    cfg = load_config(out / 'params.yaml')
    assert cfg.plant.model == 'velocity_lag' and cfg.sensing.control_delay == 2
    sim = simulate(cfg)
    assert_bag_odometry_is(out / 'bag', sim.odom[0], cfg.scenario.dt_control)
    # the models really acted: odometry is noisy and held, the plant is not the torque one
    noise = np.abs(sim.odom[0][:, :2] - sim.state[0][:, :2])
    assert noise.max() > 1e-3
    assert np.array_equal(sim.odom[0][1], sim.odom[0][0]) and np.array_equal(sim.odom[0][2], sim.odom[0][0])
    torque = simulate(cfg.replace(**{'plant.model': 'torque'}))
    assert np.abs(torque.state[0] - sim.state[0]).max() > 1e-2
    assert np.abs(sim.state[0][:, 3]).max() <= 6.0 + 1e-12  # velocity saturation held

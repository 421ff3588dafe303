"""Time scaling in lockstep equals the offline simulator's (issue 21 item 4).

A robot whose driver saturates at half the reference's speed, with noisy odometry: the
reference of each step waits for it by the rule of core.time_scaling, in the ROS graph
(separate processes, lockstep, bag read back with mcap_ros2) exactly as offline.
"""
import numpy as np

from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.testing.bags import assert_every_step, assert_states_equal, odom_states
from diffbot_interception.testing.rosgraph import run_bringup

SLOW = ('scenario.trajectory=circle', 'scenario.v_d=0.3', 'scenario.w_d=0.6',
        'scenario.ref_x0=0.0', 'scenario.ref_y0=0.0', 'scenario.ref_theta0=0.0',
        'scenario.x0=0.0', 'scenario.y0=0.0', 'scenario.theta0=0.0',
        'scenario.dt_control=0.02', 'scenario.dt_plant=0.002', 'plant.model=velocity_lag',
        'plant.v_max=0.15', 'plant.tau_v=0.05', 'plant.tau_w=0.05', 'perturbation.enabled=false',
        'sensing.noise_xy=0.002', 'sensing.seed=3', 'scenario.lag_slow=0.01', 'scenario.lag_stop=0.08')


def test_lockstep_scales_the_reference_as_the_simulator_does(tmp_path):
    out = tmp_path / 'run'
    proc = run_bringup(out, '--duration', '4', '--strategy', 'interception', '--set', *SLOW,
                       'strategy.horizon=0.5')
    assert proc.returncode == 0, proc.stderr + proc.stdout
    cfg = load_config(out / 'params.yaml')
    sim = simulate(cfg)
    stamps, odom = odom_states(out / 'bag')
    ref_stamps, ref = odom_states(out / 'bag', topic='/reference')
    assert np.array_equal(ref_stamps, stamps), 'a step without its reference, or one ahead of its odometry'
    assert_every_step(stamps, cfg.scenario.dt_control, len(sim.t))
    own = sim.reference(0)
    assert not np.allclose(own, sim.ref), 'the rule never acted: nothing is compared'
    assert_states_equal(ref, own, 'reference deviates by')
    assert np.abs(odom - sim.odom[0]).max() < 1e-9

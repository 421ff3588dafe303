"""The plant node's stepper (core.plant_run) against the batch simulator, and its command hold.

:class:`PlantRun` fed the simulator's own commands, one control period each, must give the
simulator's true state, odometry (noise and hold) and torques bit for bit: the lockstep graph
equals the simulator only if it does.
"""
import math

import numpy as np
import pytest

from diffbot_interception.core.dynamics import pack_dynamics
from diffbot_interception.core.params import load_config
from diffbot_interception.core.plant_run import CommandHold, PlantRun
from diffbot_interception.core.simulate import simulate

LAG_NOISY_DELAYED = {'plant.model': 'velocity_lag', 'plant.tau_v': 0.05, 'plant.tau_w': 0.03,
                     'sensing.noise_xy': 0.005, 'sensing.noise_theta': 0.01, 'sensing.seed': 3,
                     'sensing.odom_every': 2, 'sensing.control_delay': 1}


@pytest.mark.parametrize('over', [{}, LAG_NOISY_DELAYED], ids=['torque', 'velocity_lag'])
def test_plant_run_replays_the_simulator_bit_for_bit(paper_yaml, over):
    cfg = load_config(paper_yaml, {'scenario.duration': 2.0, **over})
    sim = simulate(cfg)
    dp = pack_dynamics(cfg.dynamics)
    run = PlantRun(cfg, 0, dp)
    state, odom, torque = [run.s[:5].copy()], [np.array(run.odometry(0))], []
    for k in range(len(sim.t) - 1):
        _, inputs = run.advance(*sim.cmd[0, k], run.timing.n_sub, dp)
        state.append(run.s[:5].copy())
        odom.append(np.array(run.odometry(run.t_ns)))
        torque.append(inputs[:2])
    assert run.t_ns == run.end_ns and run.over and run.steps_to(run.end_ns + 10**9) == 0
    np.testing.assert_array_equal(np.array(state), sim.state[0])
    np.testing.assert_array_equal(np.array(odom), sim.odom[0])
    np.testing.assert_array_equal(np.array(torque), sim.torque[0, :-1])
    if over:  # the noise is on: what /odom reports is not the true state
        assert np.abs(np.array(odom) - np.array(state)).max() > 1e-4


def test_command_hold_brakes_before_the_first_command_and_after_the_timeout():
    hold = CommandHold(0.3)
    assert hold.command(10**9) == (0.0, 0.0, False)  # nothing came yet: no timeout counted
    hold.take(0.5, -0.2, 10**9)
    assert hold.command(10**9 + 290_000_000) == (0.5, -0.2, False)  # 0.29 s old: still in force
    assert hold.command(10**9 + 310_000_000) == (0.0, 0.0, True)
    hold.take(math.inf, 0.0, 2 * 10**9)  # the node drops non-finite ones before this
    assert hold.command(2 * 10**9)[0] == math.inf

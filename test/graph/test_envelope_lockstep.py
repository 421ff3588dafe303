"""Lockstep still equals the offline simulator with the safety envelope acting (issue 21
item 5): the same core.controllers.limit_command in the controller node and in the batch
simulator, with the curvature-keeping saturation, a reverse limit and a deceleration limit
apart from acceleration all active on the paper scenario."""

import numpy as np
import pytest

from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.testing.bags import stamped_commands
from diffbot_interception.testing.rosgraph import run_bringup

pytestmark = pytest.mark.timeout(150)
ENVELOPE = ['limits.v_max=3.0', 'limits.w_max=2.5', 'limits.v_reverse_max=0.2',
            'limits.a_max=20.0', 'limits.decel_max=40.0', 'limits.alpha_max=30.0',
            'limits.alpha_decel_max=60.0', 'limits.saturation=curvature']


def test_lockstep_with_the_envelope_equals_the_simulator(tmp_path):
    out = tmp_path / 'run'
    proc = run_bringup(out, '--duration', '2.0', '--strategy', 'reference', '--set', *ENVELOPE)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    cfg = load_config(out / 'params.yaml')
    assert cfg.limits.saturation == 'curvature' and cfg.limits.v_reverse_max == 0.2
    sim = simulate(cfg)
    cmd = sim.cmd[0]
    # the envelope acts in this run: w at its bound, v braking at decel_max (not a_max)
    dt = cfg.scenario.dt_control
    assert np.isclose(np.abs(cmd[:, 1]).max(), 2.5)
    assert np.isclose(np.diff(cmd[:, 0]).min(), -40.0 * dt) and np.diff(cmd[:, 0]).max() <= 20.0 * dt + 1e-12
    rows = stamped_commands(out / 'bag')
    steps = {int(round(t / (cfg.scenario.dt_control * 1e9))): vw for t, vw in rows.items()}
    common = sorted(k for k in steps if k < len(sim.t))
    assert len(common) >= len(sim.t) - 2, 'commands missing from the bag'
    diff = max(abs(steps[k][0] - cmd[k, 0]) + abs(steps[k][1] - cmd[k, 1]) for k in common)
    assert diff < 1e-9, f'graph commands differ from the simulator by {diff:.3g}'

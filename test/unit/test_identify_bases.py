"""Issue 22 item 2 offline: bases unlike our models (standin_bases.py), saturating bags, refusals.

The stand-ins' odometry comes from their own side-by-side dynamics (standin_bases), the
saturating driver's from test_sysid's stand-in; identify runs in-process on arrays, the CLI
as a subprocess on real MCAP bags (test_identify_cli.write_bag).
"""
import math

import numpy as np
import pytest
from test_identify_cli import cli, write_bag
from test_sysid import PNG_MAGIC, standin

from diffbot_interception.identification.excitation import excitation_profile
from diffbot_interception.identification.sysid import identification_params, identify
from diffbot_interception.testing import standin_bases


def fit(odom, cmd):
    return identify(*cmd, odom['t'], odom['x'], odom['y'], odom['theta'], odom['v'], odom['w'])


@pytest.fixture(scope='module')
def skid():
    cmd = excitation_profile(20.0, 0.6, 1.2, 0.02)
    return cmd, fit(standin_bases.simulate_offline('skid', *cmd, seed=1), cmd)


@pytest.fixture(scope='module')
def gain():
    cmd = excitation_profile(20.0, 0.5, 1.5, 0.02)
    return cmd, fit(standin_bases.simulate_offline('gain', *cmd, seed=2), cmd)


def test_a_gain_is_a_gain_not_a_saturation(gain):
    _, ident = gain
    assert ident.v.k == pytest.approx(0.7, rel=0.03) and ident.w.k == pytest.approx(0.5, rel=0.03)
    assert math.isnan(ident.v.u_max) and math.isnan(ident.w.u_max)
    assert ident.v.r2_holdout >= 0.9 and ident.w.r2_holdout >= 0.9
    assert ident.v.model == 'k' and ident.w.reason.startswith('lag + gain: held-out R^2')
    p = identification_params(ident, margin=0.9)
    # limits in command space: 0.9 x what the robot achieved, divided by the gain
    assert p['limits.w_max'] == pytest.approx(0.9 * ident.w.y_peak / ident.w.k)
    assert p['limits.w_max'] == pytest.approx(0.9 * 1.5, rel=0.05)  # the range commanded
    assert p['plant.k_w'] == ident.w.k and p['limits.gain_w'] == ident.w.k


def test_skid_steer_turning_at_a_third_of_its_command_is_fitted(skid):
    _, ident = skid
    assert 0.3 <= ident.w.k <= 0.5
    assert math.isnan(ident.w.u_max)  # never mistaken for a saturation
    assert ident.v.r2_holdout >= 0.9 and ident.w.r2_holdout >= 0.9
    names = [kind for kind, _, _ in ident.w.candidates]
    assert sorted(names) == sorted(['', 'u', 'a', 'ua', 'k', 'ku', 'ka', 'kua'])
    assert ident.w.model.startswith('k')


def test_the_first_order_robot_keeps_a_gain_of_exactly_one():
    cmd = excitation_profile(20.0, 0.5, 1.5, 0.02)
    odom = standin(*cmd, ((0.05, 0.03, 0.4, None), (0.08, 0.03, None, 4.0)),
                   {'v': 0.01, 'w': 0.02, 'xy': 0.002, 'theta': 0.005}, seed=4)
    ident = fit(odom, cmd)
    assert ident.v.k == 1.0 and ident.w.k == 1.0
    assert ident.v.model == 'u' and ident.w.model == 'a'


def test_a_tracking_run_far_beyond_the_saturation_is_fitted_not_refused():
    """Issue 22's case 3: commands up to 50 rad/s to a driver that saturates at 12."""
    t = np.arange(0.0, 20.0, 0.02)
    rng = np.random.default_rng(3)
    w = np.repeat(rng.uniform(-50.0, 50.0, t.size // 25 + 1), 25)[:t.size]
    v = 0.3 * np.sign(np.sin(0.7 * t))
    odom = standin(t, v, w, ((0.05, 0.02, None, None), (0.08, 0.02, 12.0, None)),
                   {'v': 0.01, 'w': 0.05, 'xy': 0.002, 'theta': 0.005}, seed=5)
    ident = fit(odom, (t, v, w))
    assert ident.w.u_max == pytest.approx(12.0, rel=0.03)
    assert ident.w.r2_holdout >= 0.9


def test_a_fit_below_the_held_out_bar_is_refused_saying_what_to_try(tmp_path, gain):
    """Odometry of one excitation against the commands of another: the robot moved, but
    not as commanded."""
    cmd, _ = gain
    other = excitation_profile(20.0, 0.5, 1.5, 0.02)
    t, v, w = other
    odom = standin_bases.simulate_offline('gain', t, -np.roll(v, 300), np.roll(w, 400), seed=6)
    bag = write_bag(tmp_path / 'bag', cmd, odom)
    proc = cli(bag, '--out', tmp_path / 'robot.yaml')
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'held-out R^2' in proc.stderr and 'try a longer excitation' in proc.stderr
    assert 'no motion' not in proc.stderr and proc.stderr.count('\n') == 1
    assert not (tmp_path / 'robot.yaml').exists()
    assert (tmp_path / 'robot_fit.png').read_bytes().startswith(PNG_MAGIC)


def test_identifys_circle_asks_what_the_robot_achieves_not_its_command_limits(skid, tmp_path):
    """The default circle identify writes is in achieved units: its turn rate is at most half
    of what the robot achieves (limits.w_max x limits.gain_w), not half the command limit
    (found run by hand: the skid stand-in, turning at 0.43 x its command, got a 0.48 rad/s
    circle above the 0.42 rad/s it can turn, and tune drove both gains to zero)."""
    from diffbot_interception.core.params import load_config
    from diffbot_interception.identification.profile import identified_params_file
    _, ident = skid
    cfg = identified_params_file(ident, load_config(None), tmp_path / 'robot.yaml', scenario=True).cfg
    achieved_w = cfg.limits.w_max * cfg.limits.gain_w
    assert cfg.limits.gain_w < 0.6
    assert abs(cfg.scenario.w_d) <= 0.5 * achieved_w + 1e-12
    assert cfg.scenario.v_d == pytest.approx(0.5 * cfg.limits.v_max * cfg.limits.gain_v)

"""Issue 22 item 2: the coupled skid-steer model (core.skid_lag), its fit and its plant.

The fit's data come from the stand-in bases' own dynamics (testing.standin_bases), not from
the model; the plant is checked against the model's own offline simulation and against
velocity_lag when its coupling and slip are zero.
"""
import numpy as np
import pytest

from diffbot_interception.core.params import default_config_path, load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.core.skid_lag import simulate_skid, skid_velocities
from diffbot_interception.identification.excitation import excitation_profile
from diffbot_interception.identification.sysid import identification_params, identify
from diffbot_interception.testing import standin_bases

P = {'k_v': 0.95, 'k_w': 0.33, 'k_vw': 0.01, 'k_wv': 0.03, 'k_s': 0.11, 'tau_v': 0.07,
     'tau_w': 0.06, 'tau_s': 0.8, 'delay': 0.02}
NAN = float('nan')


def fit(kind, v_max, w_max, seed):
    cmd = excitation_profile(20.0, v_max, w_max, 0.02)
    o = standin_bases.simulate_offline(kind, *cmd, seed=seed)
    return identify(*cmd, o['t'], o['x'], o['y'], o['theta'], o['v'], o['w'])


def test_the_kernel_stepped_on_a_fine_grid_is_the_fitted_simulation():
    t = np.arange(0.0, 6.0, 0.02)
    u_v = np.where((t >= 0.2) & (t < 3.0), 0.3, 0.0)  # from rest (the fit's u[0] holds before t[0])
    u_w = np.where((t > 1.0) & (t < 4.5), 0.8, np.where(t >= 4.5, -0.5, 0.0))
    v_fit, w_fit = simulate_skid(t, u_v, u_w, P)
    h, d = 1e-3, int(round(P['delay'] / 1e-3))
    v = w = z = 0.0
    out = []
    fine = np.arange(0.0, 6.0, h)
    k = np.searchsorted(t, fine - P['delay'] + 1e-12, side='right') - 1
    for i in range(fine.size):
        uv, uw = (u_v[k[i]], u_w[k[i]]) if i >= d else (0.0, 0.0)
        if i % 20 == 0:
            out.append((v, w))
        v, w, z = skid_velocities(v, w, z, uv, uw, P['k_v'], P['k_w'], P['k_vw'], P['k_wv'],
                                  P['k_s'], P['tau_v'], P['tau_w'], P['tau_s'], NAN, NAN, NAN,
                                  NAN, h)
    out = np.array(out)[:t.size]
    assert np.max(np.abs(out[:, 0] - v_fit)) < 2e-3 and np.max(np.abs(out[:, 1] - w_fit)) < 5e-3
    # the yaw rate creeps up during the turn: from k_w toward k_w + k_s of its command
    early, late = w_fit[np.searchsorted(t, 1.25)], w_fit[np.searchsorted(t, 4.4)]
    assert early < 0.9 * late and late == pytest.approx(0.8 * (P['k_w'] + P['k_s']), rel=0.05)


def _config(**plant):
    cfg = load_config(default_config_path('real_robot.yaml'))
    return cfg.replace(**{'scenario.duration': 4.0, **{f'plant.{k}': v for k, v in plant.items()}})


def test_the_plant_without_coupling_and_slip_is_velocity_lag_and_starts_each_run_at_rest():
    base = {'tau_v': 0.07, 'tau_w': 0.06, 'k_v': 0.9, 'k_w': 0.4, 'delay': 0.02}
    lag = simulate(_config(model='velocity_lag', **base))
    skid0 = simulate(_config(model='skid_lag', **base))
    np.testing.assert_allclose(skid0.state, lag.state, atol=1e-12)
    cfg = _config(model='skid_lag', k_vw=0.01, k_wv=0.05, k_slip=0.15, tau_slip=0.5, **base)
    a, b = simulate(cfg), simulate(cfg)  # the slip's state does not leak into the next run
    np.testing.assert_array_equal(a.state, b.state)
    assert np.max(np.abs(a.state - lag.state)) > 1e-3  # and the coupling and slip act


def test_the_skid_stand_in_gets_the_coupled_model_with_its_slip():
    ident = fit('skid', 0.6, 1.2, seed=1)
    assert ident.coupled, ident.skid.reason
    p = ident.skid.params
    steady = p['k_w'] + p['k_s']
    # the stand-in's yaw rate: 1/3.2 of its command at the start of a turn, 1/2.25 after
    assert 0.27 <= p['k_w'] <= 0.37 and 0.40 <= steady <= 0.48
    assert p['k_wv'] > 0.0 and p['k_vw'] > 0.0  # the stronger right side
    assert min(ident.skid.r2_holdout) >= 0.9
    assert ident.skid.r2_holdout[1] > ident.w.r2_holdout
    params = identification_params(ident)
    assert params['plant.model'] == 'skid_lag' and params['limits.gain_w'] == pytest.approx(steady)
    assert params['plant.k_slip'] == pytest.approx(p['k_s'])
    assert 'coupled skid-steer (skid_lag)' in ident.skid.reason and 'chosen' in ident.skid.reason


def test_the_gain_stand_in_keeps_its_per_channel_model():
    ident = fit('gain', 0.5, 1.5, seed=2)
    assert not ident.coupled, ident.skid.reason
    assert identification_params(ident)['plant.model'] == 'velocity_lag'

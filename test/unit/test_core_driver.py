"""The realistic driver (core.driver) and the in-loop metrics of the batch simulator.

Analytic checks of the velocity lag (step response, delay, saturation, rate limits),
the odometry noise (statistics; the same per run whatever the batch, chunk or thread
count), and the per-run measures the compiled loop accumulates against
core.metrics.run_metrics on the recorded arrays.
"""
import math

import numba
import numpy as np
import pytest

from diffbot_interception.core import driver
from diffbot_interception.core.metrics import energy_of_samples, run_metrics, wheel_energy
from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate

LAG = {'plant.model': 'velocity_lag', 'plant.tau_v': 0.05, 'plant.tau_w': 0.03}
NOISY = {'sensing.noise_xy': 0.005, 'sensing.noise_theta': 0.01, 'sensing.seed': 3,
         'sensing.odom_every': 2, 'sensing.control_delay': 1}


@pytest.fixture(scope='module')
def base(paper_yaml):
    return load_config(paper_yaml, {'scenario.duration': 4.0})


def _step_config(base, **over):
    """Robot at rest on the line, commanded by Kanayama with no error: v_c = v_r = 1 m/s."""
    flat = {'scenario.trajectory': 'line', 'scenario.v_d': 1.0, 'scenario.w_d': 0.0,
            'scenario.ref_x0': 0.0, 'scenario.ref_y0': 0.0, 'scenario.ref_theta0': 0.0,
            'scenario.x0': 0.0, 'scenario.y0': 0.0, 'scenario.theta0': 0.0,
            'kanayama.k_x': 0.0, 'kanayama.k_y': 0.0, 'kanayama.k_theta': 0.0,
            'controller.name': 'kanayama', 'strategy.name': 'reference',
            'perturbation.enabled': False, 'scenario.duration': 0.5, **LAG}
    flat.update(over)
    return base.replace(**flat)


def test_velocity_lag_step_response_is_the_first_order_solution(base):
    cfg = _step_config(base, **{'plant.delay': 0.02})
    res = simulate(cfg)
    t, v = res.t, res.state[0, :, 3]
    # v(t) = 1 - exp(-(t - D)/tau) after the delay D; the command of step k acts from t_k
    expected = np.where(t > 0.02, 1.0 - np.exp(-np.maximum(t - 0.02, 0.0) / 0.05), 0.0)
    assert np.abs(v - expected).max() < 1e-9
    assert abs(np.interp(0.07, t, v) - (1 - math.exp(-1))) < 1e-9  # 63 % one tau after


def test_velocity_lag_saturation_and_rate_limit(base):
    res = simulate(_step_config(base, **{'plant.v_max': 0.6, 'plant.a_max': 2.0}))
    v = res.state[0, :, 3]
    assert v.max() <= 0.6 + 1e-12
    assert np.diff(v).max() <= 2.0 * 1e-3 + 1e-12  # |dv/dt| <= a_max per 1 ms step
    # a ramp at a_max until the lag's own rate (0.6 - v)/tau falls below it (v = 0.5 at
    # 0.25 s), then the exponential: 0.6 - 0.1 exp(-(t - 0.25)/tau)
    assert v[100] == pytest.approx(0.2, abs=1e-9) and v[250] == pytest.approx(0.5, abs=1e-9)
    assert v[-1] == pytest.approx(0.6 - 0.1 * math.exp(-0.25 / 0.05), abs=2e-5)


def test_control_delay_shifts_the_command_by_whole_steps(base):
    cfg = _step_config(base, **{'scenario.dt_control': 0.002, 'sensing.control_delay': 3})
    shifted = simulate(cfg).state[0, :, 3]
    plain = simulate(cfg.replace(**{'sensing.control_delay': 0})).state[0, :, 3]
    assert np.array_equal(shifted[3:], plain[:-3]) and not shifted[:3].any()


def test_gauss_is_standard_normal_and_reproducible():
    draws = np.array([driver.gauss(11, k, c) for k in range(20000) for c in range(3)])
    assert abs(draws.mean()) < 0.02 and abs(draws.std() - 1.0) < 0.02
    assert abs(np.mean(np.abs(draws) < 1.0) - 0.6827) < 0.01
    assert driver.gauss(11, 5, 1) == driver.gauss.py_func(11, 5, 1)
    assert driver.gauss(11, 5, 1) != driver.gauss(12, 5, 1)


def test_noise_is_per_run_whatever_the_batch_and_threads(base):
    cfg = base.replace(**LAG, **NOISY)
    seeds = [[1.0], [2.0], [3.0], [4.0]]
    alone = [simulate(cfg.replace(**{'sensing.seed': int(s[0])}), record=False).stats[0]
             for s in seeds]
    from diffbot_interception.core import simulate as sim
    vec = sim.batch_vectors(cfg, (), np.zeros((4, 0)))
    vec['PP'][:, driver.P_SEED] = np.ravel(seeds)
    before = numba.get_num_threads()
    try:
        for threads in (1, before):
            numba.set_num_threads(threads)
            batch = sim.simulate_vectors(vec, sim.Timing.of(cfg.scenario), record=False)
            assert np.array_equal(batch.stats, np.array(alone))
    finally:
        numba.set_num_threads(before)
    assert len({float(a[0]) for a in alone}) == 4  # the seeds do change the runs


CASES = {
    'paper': {},
    'hptc_reference': {'controller.name': 'hptc', 'strategy.name': 'reference'},
    'lag_noisy': {**LAG, **NOISY, 'plant.delay': 0.004},
    'no_perturbation_2ms': {'perturbation.enabled': False, 'scenario.dt_control': 0.002,
                            'dynamics.tau_max': 2.0},
}


@pytest.mark.parametrize('case', CASES)
def test_in_loop_metrics_equal_run_metrics_of_the_recorded_arrays(base, case):
    cfg = base.replace(**CASES[case])
    rec = simulate(cfg)
    fast = simulate(cfg, record=False)
    assert np.array_equal(rec.stats, fast.stats)  # recording changes nothing
    n = int(rec.n_valid[0])
    energy = wheel_energy(*rec.energy[0, :n].sum(axis=0), cfg.plant.model)
    want = run_metrics(rec.t[:n], rec.err[0, :n], rec.theta_e_pose[0, :n], rec.cmd[0, :n], cfg,
                       rec.guard_activations[0], rec.nonfinite[0], energy)
    got = fast.metrics(0, cfg)
    assert set(got) == set(want)
    _close(got, want)


def _close(got, want, path=''):
    if isinstance(want, dict):
        for k in want:
            _close(got[k], want[k], f'{path}.{k}')
    elif isinstance(want, float) and math.isnan(want):
        assert math.isnan(got), path
    elif isinstance(want, float):
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12), path
    else:
        assert got == want, path


def test_energy_of_samples_equals_the_in_loop_integral_at_one_plant_step_per_control(base):
    cfg = base.replace(**{'dynamics.tau_max': 3.0})
    res = simulate(cfg)
    from diffbot_interception.core.dynamics import pack_robot, wheel_speeds
    rp = pack_robot(cfg.robot, cfg.plant.mass_scale, cfg.plant.inertia_scale)
    speeds = np.array([wheel_speeds(v, w, rp) for v, w in res.state[0, :, 3:5]])
    sampled = energy_of_samples(res.t, res.torque[0], speeds)
    in_loop = res.metrics(0, cfg)['energy']
    for k in ('tau2_R', 'tau2_L', 'abs_power_R', 'abs_power_L'):
        assert sampled[k] == pytest.approx(in_loop[k], rel=1e-9)
    assert 0 < in_loop['total'] < math.inf

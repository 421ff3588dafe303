"""The paper's scenario (section 4) with the paper's gains (Tables 2-4), run by the core.

Unperturbed: reference and interception (FOSMC) converge below eps_c = 0.05 within
1.5 s, line_of_sight has the largest J of the three FOSMC strategies.  The paper's
lambdas violate (24): the singularity guard acts, commands stay finite; the bounded
lambda2 schedule never needs the guard.
"""
import math

import numpy as np
import pytest

from diffbot_interception.core.metrics import convergence_time, run_metrics
from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import cost, simulate

FOSMC_STRATEGIES = ('reference', 'line_of_sight', 'interception')


@pytest.fixture(scope='module')
def unperturbed(paper_yaml):
    """{strategy: (cfg, SimResult)} for FOSMC with Table 3's gains, no perturbation."""
    out = {}
    for s in FOSMC_STRATEGIES:
        cfg = load_config(paper_yaml, {'perturbation.enabled': False, 'strategy.name': s})
        out[s] = cfg, simulate(cfg)
    return out


def test_scenario_file_is_the_papers(paper_yaml):
    cfg = load_config(paper_yaml)
    r, sc, f = cfg.robot, cfg.scenario, cfg.fosmc
    assert (r.L, r.R, r.m, r.I, r.d, r.I_w) == (0.15, 0.03, 4.5, 3.0, 0.0, 0.0)  # Table 1, sec. 4
    assert (sc.x0, sc.y0, sc.theta0) == (6.0, 2.0, math.pi)
    assert (sc.ref_x0, sc.ref_y0, sc.ref_theta0, sc.v_d, sc.w_d) == (4.0, 0.0, math.pi / 2, 4.0, 1.0)
    assert (f.phi, f.lambda1, f.lambda2, f.lambda3) == (0.5, 1.0, 6.0, 1.0)  # Table 2
    assert f.gains_reference == (32.5166, 44.9584)  # Table 3
    assert f.gains_line_of_sight == (0.9444, 82.9444)
    assert f.gains_interception == (13.1741, 32.7398)
    h = cfg.hptc
    assert (h.gamma1, h.gamma2, h.t_p, h.gains, h.phi) == (0.01, 0.01, 0.001, (43.514, 92.6234), 0.2)
    p = cfg.perturbation
    assert (p.enabled, p.t_start, p.t_end, p.v_amp, p.v_freq, p.w_amp, p.w_freq) == (
        True, 3.0, 4.0, 4.0, 2.0, 3.0, 1.0)  # (30)
    assert (sc.duration, sc.dt_plant) == (10.0, 0.001)


@pytest.mark.parametrize('strategy', ['reference', 'interception'])
def test_reference_and_interception_converge_within_1_5_s(unperturbed, strategy):
    cfg, r = unperturbed[strategy]
    T_c = convergence_time(r.t, r.err[0], 0.05, math.inf)
    assert 0.0 < T_c < 1.5, T_c
    assert np.abs(r.err[0, r.t >= T_c]).max() < 0.05
    assert not r.diverged[0] and r.nonfinite[0] == 0


def test_line_of_sight_has_the_largest_cost(unperturbed):
    J = {s: unperturbed[s][1].J_own[0] for s in FOSMC_STRATEGIES}
    J_pose = {s: unperturbed[s][1].J_pose[0] for s in FOSMC_STRATEGIES}
    for table in (J, J_pose):
        assert max(table, key=table.get) == 'line_of_sight', table
    # Table 3's headline: the interception strategy has the smallest own cost
    assert J['interception'] < J['reference'] < J['line_of_sight'], J


def test_paper_lambdas_make_the_guard_act_and_commands_stay_finite(unperturbed):
    cfg, r = unperturbed['reference']
    # (24) is violated: x_e crosses -lambda3/lambda2 = -1/6 early in the run (DESIGN.md: ~0.13 s)
    x_e = r.err[0, :, 0]
    crossing = r.t[np.nonzero(np.diff(np.sign(x_e + 1.0 / 6.0)))[0]]
    assert crossing.size and 0.05 < crossing[0] < 0.3, crossing
    assert r.guard_activations[0] > 0
    assert np.isfinite(r.cmd).all() and r.nonfinite[0] == 0
    for s in FOSMC_STRATEGIES:
        assert np.isfinite(unperturbed[s][1].cmd).all(), s


@pytest.mark.parametrize('strategy', FOSMC_STRATEGIES)
@pytest.mark.parametrize('perturbed', [False, True])
def test_bounded_schedule_never_needs_the_guard(paper_yaml, strategy, perturbed):
    cfg = load_config(paper_yaml, {'perturbation.enabled': perturbed, 'strategy.name': strategy,
                                   'fosmc.lambda2_schedule': 'bounded'})
    r = simulate(cfg)
    assert r.guard_activations[0] == 0
    assert np.isfinite(r.cmd).all() and not r.diverged[0]


@pytest.mark.parametrize('controller, strategy', [('fosmc', s) for s in FOSMC_STRATEGIES]
                         + [('hptc', 'reference')])
def test_paper_combinations_with_perturbation_stay_bounded(paper_yaml, controller, strategy):
    """The four paper runs (Tables 3-5) under (30): finite, no divergence, metrics computed."""
    cfg = load_config(paper_yaml, {'controller.name': controller, 'strategy.name': strategy})
    r = simulate(cfg)
    m = run_metrics(r.t, r.err[0], r.theta_e_pose[0], r.cmd[0], cfg, r.guard_activations[0],
                    r.nonfinite[0])
    assert np.isfinite(r.state).all() and not r.diverged[0]
    assert m['J_itse_own'] == pytest.approx(r.J_own[0], rel=1e-9)
    assert m['J_itse_pose'] == pytest.approx(r.J_pose[0], rel=1e-9)
    assert m['peak_error']['during']['x_e'] is not None
    assert np.abs(r.err[0, r.t > 9.0, :2]).max() < 0.5  # back on the circle after the window


def test_cost_mode_equals_recorded_run(paper_yaml):
    """cost() (record=False, as PSO calls it) gives the J of the recorded simulation."""
    cfg = load_config(paper_yaml, {'scenario.duration': 3.0})
    X = np.array([[13.1741, 32.7398, 0.3], [5.0, 20.0, 0.1], [30.0, 60.0, 0.6]])
    names = ('g1', 'g2', 'T_h')
    J = cost(cfg, names, X)
    assert J.shape == (3,)
    rec = simulate(cfg, names, X, record=True)
    np.testing.assert_array_equal(J, rec.J_own)
    np.testing.assert_array_equal(cost(cfg, names, X, 'pose'), rec.J_pose)
    # a run whose state turns non-finite is stopped as diverged and costs +inf; the
    # other rows of the batch are unaffected
    J = cost(cfg, names, np.vstack([X, [[13.1741, 32.7398, math.nan]]]))
    assert J[3] == math.inf
    np.testing.assert_array_equal(J[:3], rec.J_own)


def test_cost_refuses_an_out_of_range_row_naming_the_parameter(paper_yaml):
    """A finite value outside the tunable's range, in any row, refuses the batch with one
    line naming the tunable, its config key and the range (PSO keeps to its bounds, so
    it is the caller's error); a non-finite row only costs +inf (see the test above)."""
    cfg = load_config(paper_yaml, {'scenario.duration': 0.5})
    for name, key in (('phi', 'fosmc.phi'), ('lambda1', 'fosmc.lambda1')):
        for X in ([[0.5], [0.0]], [[0.0], [0.5]]):
            with pytest.raises(ValueError) as info:
                cost(cfg, (name,), X)
            msg = str(info.value)
            assert f"'{name}'" in msg and key in msg and '[1e-06, 1e+06]' in msg, msg
            assert len(msg.splitlines()) == 1
        J = cost(cfg, (name,), [[0.5], [1.0]])  # the same batch in range runs
        assert J.shape == (2,) and np.isfinite(J).all() and J[0] != J[1], J

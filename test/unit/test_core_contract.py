"""The contract every control law and every desired-orientation strategy passes.

Controllers: FOSMC (constant and bounded lambda2 schedule), HPTC, Kanayama.  Strategies:
reference, line_of_sight, interception with tangent and with trajectory prediction.
(i) finite outputs for random finite inputs, singular points included; (ii) zero error
gives the feed-forward (v_r, w_r); (iii) batch equals scalar, compiled equals Python.
"""
import functools
import json
import math
import os
import subprocess
import sys

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from diffbot_interception.core import angles, driver, dynamics, metrics, rollout, trajectories, transform, velocity_lag
from diffbot_interception.core import controllers as ctl
from diffbot_interception.core import simulate as sim
from diffbot_interception.core.controllers import control, pack_controller
from diffbot_interception.core.params import load_config
from diffbot_interception.core.paths import timed as path
from diffbot_interception.core.simulate import simulate
from diffbot_interception.core.timebase import Timing
from diffbot_interception.core.trajectories import pack_trajectory, reference_state
from diffbot_interception.core.transform import pack_strategy, tracking_error

CONTROLLERS = {
    'fosmc': {'controller.name': 'fosmc'},
    'fosmc_bounded': {'controller.name': 'fosmc', 'fosmc.lambda2_schedule': 'bounded'},
    'hptc': {'controller.name': 'hptc'},
    'kanayama': {'controller.name': 'kanayama'},
}
STRATEGIES = {
    'reference': {'strategy.name': 'reference'},
    'line_of_sight': {'strategy.name': 'line_of_sight'},
    'interception_tangent': {'strategy.name': 'interception', 'strategy.prediction': 'tangent'},
    'interception_trajectory': {'strategy.name': 'interception', 'strategy.prediction': 'trajectory'},
}
CASES = [(c, s) for c in CONTROLLERS for s in STRATEGIES]
CASE_IDS = [f'{c}-{s}' for c, s in CASES]


def case_config(paper_yaml, controller, strategy, **extra):
    return load_config(paper_yaml, {**CONTROLLERS[controller], **STRATEGIES[strategy], **extra})


@functools.lru_cache(maxsize=None)
def _case_cp(paper_yaml, controller, strategy):
    return pack_controller(case_config(paper_yaml, controller, strategy))


def case_cp(paper_yaml, controller, strategy):
    """The packed controller vector of a case (a fresh copy: tests may modify it)."""
    return _case_cp(paper_yaml, controller, strategy).copy()


@functools.lru_cache(maxsize=None)
def _packed_strategy(paper_yaml, strategy, trajectory):
    over = {'scenario.trajectory': trajectory}
    if trajectory == 'path':  # a lemniscate at 1 m/s, laid out at the robot's start
        over.update({'scenario.v_d': 1.0, 'scenario.anchor': 'robot'})
    cfg = load_config(paper_yaml, {**STRATEGIES[strategy], **over})
    return pack_strategy(cfg.strategy), _trajectory_vector(cfg)


def _trajectory_vector(cfg):
    """tp of ``cfg``; a path trajectory follows a lemniscate (no file needed)."""
    from diffbot_interception.core.paths.timed import lemniscate
    from diffbot_interception.core.reference import build_reference, offline_anchor
    points = lemniscate(2.0, 200) if cfg.scenario.trajectory == 'path' else None
    return build_reference(cfg, points, offline_anchor(cfg)).tp


def _strategy_vectors(paper_yaml, strategy, trajectory):
    return tuple(a.copy() for a in _packed_strategy(paper_yaml, strategy, trajectory))


def tunable_names(controller, strategy):
    names = ('k_x', 'k_y', 'k_theta') if controller == 'kanayama' else ('g1', 'g2', 'phi')
    return names + (('T_h',) if strategy.startswith('interception') else ())


big = st.floats(-1e3, 1e3, allow_nan=False)
special_x = st.sampled_from([0.0, -1.0 / 6.0, math.nextafter(-1.0 / 6.0, 0.0), -1e-300, 5e-324])
FINITE = settings(max_examples=120, deadline=None)


# --- (i) finite outputs ------------------------------------------------------------------

@pytest.mark.parametrize('controller, strategy', CASES, ids=CASE_IDS)
@FINITE
@given(x_e=st.one_of(special_x, big), y_e=st.one_of(st.just(0.0), big),
       th_e=st.floats(-math.pi, math.pi), v_r=st.floats(-50, 50), w_r=st.floats(-50, 50),
       t=st.one_of(st.sampled_from([0.0, 0.001, math.nextafter(0.001, 0.0), 0.0005]),
                   st.floats(0.0, 20.0)),
       lam=st.tuples(st.floats(1e-3, 1e3), st.one_of(st.just(0.0), st.floats(1e-3, 1e3)),
                     st.floats(1e-3, 1e3)))
def test_control_law_output_is_finite(paper_yaml, controller, strategy, x_e, y_e, th_e, v_r,
                                      w_r, t, lam):
    cp = case_cp(paper_yaml, controller, strategy)
    for lambdas in ((1.0, 6.0, 1.0), lam):  # the paper's, then random ones
        cp[[ctl.L1, ctl.L2, ctl.L3]] = lambdas
        xs = (x_e, -lambdas[2] / lambdas[1]) if lambdas[1] > 0 else (x_e,)  # det B_0sigma = 0
        for x in xs:
            v, w, guard = control(t, x, y_e, th_e, v_r, w_r, cp)
            assert math.isfinite(v) and math.isfinite(w), (x, y_e, th_e, v_r, w_r, t, lambdas)
            assert guard in (0, 1)


@pytest.mark.parametrize('strategy', STRATEGIES)
@pytest.mark.parametrize('trajectory', ['circle', 'line', 'figure_eight', 'path'])
@FINITE
@given(t=st.floats(0.0, 50.0), dx=st.one_of(st.just(0.0), big), dy=st.one_of(st.just(0.0), big),
       th=st.floats(-10.0, 10.0), horizon=st.floats(0.0, 100.0))
def test_tracking_error_is_finite_and_wrapped(paper_yaml, strategy, trajectory, t, dx, dy, th,
                                              horizon):
    sp, tp = _strategy_vectors(paper_yaml, strategy, trajectory)
    sp[transform.T_H] = horizon
    x_r, y_r, th_r, v_r = reference_state(tp, t)[:4]
    out = tracking_error(sp, tp, t, x_r + dx, y_r + dy, th, x_r, y_r, th_r, v_r)
    assert all(math.isfinite(o) for o in out)
    assert -math.pi <= out[2] <= math.pi and -math.pi <= out[3] <= math.pi
    assert math.hypot(out[0], out[1]) == pytest.approx(math.hypot(dx, dy), rel=1e-9, abs=1e-9)



@pytest.mark.parametrize('strategy', STRATEGIES)
@settings(max_examples=40, deadline=None)
@given(t=st.floats(0.0, 20.0), dx=st.floats(-5, 5), dy=st.floats(-5, 5), th=st.floats(-4.0, 4.0))
def test_the_aim_is_what_the_error_is_measured_against(paper_yaml, strategy, t, dx, dy, th):
    """tracking_error_aim's (x_vr, y_vr, theta_d) are the markers' content: theta_e is
    theta_d - theta; for interception p_vr is p_r + T_h v_r (cos, sin)(theta_r), else p_r."""
    sp, tp = _strategy_vectors(paper_yaml, strategy, 'circle')
    x_r, y_r, th_r, v_r = reference_state(tp, t)[:4]
    x, y = x_r + dx, y_r + dy
    out = transform.tracking_error_aim(sp, tp, t, x, y, th, x_r, y_r, th_r, v_r)
    assert out[:4] == tracking_error(sp, tp, t, x, y, th, x_r, y_r, th_r, v_r)
    x_vr, y_vr, th_d = out[4:]
    assert out[2] == pytest.approx(transform.wrap_angle(th_d - th), abs=1e-12)
    T_h = sp[transform.T_H]
    if strategy == 'interception_tangent':
        assert (x_vr, y_vr) == pytest.approx((x_r + T_h * v_r * math.cos(th_r),
                                              y_r + T_h * v_r * math.sin(th_r)), abs=1e-12)
    elif strategy == 'interception_trajectory':
        assert (x_vr, y_vr) == pytest.approx(tuple(reference_state(tp, t + T_h)[:2]), abs=1e-12)
    if strategy.startswith('interception'):
        assert th_d == pytest.approx(math.atan2(y_vr - y, x_vr - x), abs=1e-12)
    else:
        assert (x_vr, y_vr) == (x_r, y_r)


@pytest.mark.parametrize('controller, strategy', CASES, ids=CASE_IDS)
def test_closed_loop_is_finite_under_the_perturbation(paper_yaml, controller, strategy):
    r = simulate(case_config(paper_yaml, controller, strategy, **{'scenario.duration': 4.5}))
    for name in ('state', 'err', 'theta_e_pose', 'cmd', 'torque', 'perturb', 'J_own', 'J_pose'):
        assert np.isfinite(getattr(r, name)).all(), name
    assert r.nonfinite[0] == 0 and not r.diverged[0]


# --- (ii) zero error gives the feed-forward ---------------------------------------------

@pytest.mark.parametrize('controller, strategy', CASES, ids=CASE_IDS)
@settings(max_examples=60, deadline=None)
@given(v_r=st.floats(-50, 50), w_r=st.floats(-50, 50), t=st.floats(0.001, 100.0))
def test_zero_error_gives_the_feedforward(paper_yaml, controller, strategy, v_r, w_r, t):
    cp = case_cp(paper_yaml, controller, strategy)
    v, w, guard = control(t, 0.0, 0.0, 0.0, v_r, w_r, cp)  # HPTC: t >= t_p, its FOSMC phase
    assert v == pytest.approx(v_r, rel=1e-12, abs=1e-12)
    assert w == pytest.approx(w_r, rel=1e-12, abs=1e-12)
    assert guard == 0


@settings(max_examples=40, deadline=None)
@given(v_r=st.floats(-50, 50), w_r=st.floats(-50, 50), frac=st.floats(0.0, 0.999))
def test_hptc_prescribed_phase_at_zero_error(paper_yaml, v_r, w_r, frac):
    """For t < t_p, (26) has no w_r term and is 0/0 at zero error: the guard gives w_c = 0.

    Documented deviation from the feed-forward contract (one control step with t_p = 1 ms).
    """
    cp = pack_controller(case_config(paper_yaml, 'hptc', 'reference'))
    v, w, guard = control(frac * cp[ctl.T_P], 0.0, 0.0, 0.0, v_r, w_r, cp)
    assert v == pytest.approx(v_r, rel=1e-12, abs=1e-12)
    assert w == 0.0 and guard == 1


def _on_reference(paper_yaml, strategy, t, **over):
    cfg = load_config(paper_yaml, {**STRATEGIES[strategy], **over})
    sp, tp = pack_strategy(cfg.strategy), pack_trajectory(cfg.scenario)
    x_r, y_r, th_r, v_r = reference_state(tp, t)[:4]
    return cfg, sp, tp, (x_r, y_r, th_r, v_r)


@pytest.mark.parametrize('controller', CONTROLLERS)
@pytest.mark.parametrize('strategy', ['reference', 'interception_tangent'])
@settings(max_examples=30, deadline=None)
@given(t=st.floats(0.01, 30.0), horizon=st.floats(0.01, 5.0))
def test_robot_on_the_reference_gets_the_feedforward(paper_yaml, controller, strategy, t, horizon):
    """Zero posture error: theta_TVR = theta_r, so (v_c, w_c) = (v_r, w_r) for every law."""
    cfg, sp, tp, (x_r, y_r, th_r, v_r) = _on_reference(
        paper_yaml, strategy, t, **CONTROLLERS[controller], **{'strategy.horizon': horizon})
    x_e, y_e, th_e, th_p = tracking_error(sp, tp, t, x_r, y_r, th_r, x_r, y_r, th_r, v_r)
    assert (x_e, y_e, th_p) == (0.0, 0.0, 0.0)
    assert abs(th_e) < 1e-12
    w_r = reference_state(tp, t)[4]
    v, w, _ = control(t, x_e, y_e, th_e, v_r, w_r, pack_controller(cfg))
    assert v == pytest.approx(v_r, abs=1e-9) and w == pytest.approx(w_r, abs=1e-9)


@settings(max_examples=50, deadline=None)
@given(t=st.floats(0.0, 30.0), dist=st.floats(1e-6, 1.0))
def test_line_of_sight_is_aligned_with_a_reference_straight_ahead(paper_yaml, t, dist):
    """theta_TR is singular on the reference; a small distance straight ahead gives theta_e = 0."""
    cfg, sp, tp, (x_r, y_r, th_r, v_r) = _on_reference(paper_yaml, 'line_of_sight', t)
    x, y = x_r - dist * math.cos(th_r), y_r - dist * math.sin(th_r)
    x_e, y_e, th_e, th_p = tracking_error(sp, tp, t, x, y, th_r, x_r, y_r, th_r, v_r)
    assert abs(th_e) < 1e-9 and abs(th_p) < 1e-12
    assert x_e == pytest.approx(dist, rel=1e-9) and abs(y_e) < 1e-9


@settings(max_examples=50, deadline=None)
@given(t=st.floats(0.0, 30.0), horizon=st.floats(0.01, 3.0))
def test_interception_trajectory_prediction_on_reference(paper_yaml, t, horizon):
    """On a line the exact future lies on the tangent: theta_TVR = theta_r.  On the circle
    the virtual reference is the chord end: theta_TVR = theta_r + w_d T_h / 2."""
    over = {'strategy.horizon': horizon}
    for trajectory, expected in (('line', 0.0), ('circle', 0.5 * horizon)):  # w_d = 1 rad/s
        cfg, sp, tp, (x_r, y_r, th_r, v_r) = _on_reference(
            paper_yaml, 'interception_trajectory', t, **{'scenario.trajectory': trajectory, **over})
        x_e, y_e, th_e, _ = tracking_error(sp, tp, t, x_r, y_r, th_r, x_r, y_r, th_r, v_r)
        assert th_e == pytest.approx(expected, abs=1e-9), trajectory


# --- (iii) batch equals scalar; compiled equals plain Python ------------------------------

FIELDS = ('t', 'ref', 'state', 'err', 'theta_e_pose', 'cmd', 'torque', 'perturb',
          'J_own', 'J_pose', 'guard_activations', 'nonfinite', 'diverged')


@pytest.mark.parametrize('controller, strategy', CASES, ids=CASE_IDS)
def test_batch_rows_equal_runs_alone(paper_yaml, controller, strategy):
    cfg = case_config(paper_yaml, controller, strategy, **{'scenario.duration': 0.6})
    names = tunable_names(controller, strategy)
    rng = np.random.default_rng(7)
    X = rng.uniform(0.2, 1.5, (4, len(names))) * (1.0 if controller == 'kanayama' else 20.0)
    if 'phi' in names:
        X[:, names.index('phi')] = rng.uniform(0.1, 1.0, 4)
    if 'T_h' in names:
        X[:, names.index('T_h')] = rng.uniform(0.0, 1.0, 4)
    batch = simulate(cfg, names, X)
    for i in range(X.shape[0]):
        alone = simulate(cfg, names, X[i:i + 1])
        for f in FIELDS:
            a, b = getattr(batch, f), getattr(alone, f)
            if a.ndim and a.shape[0] == X.shape[0] and f not in ('t', 'ref'):
                a = a[i:i + 1]
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=f)


def test_default_row_equals_the_config_itself(paper_yaml):
    cfg = load_config(paper_yaml, {'scenario.duration': 0.5})
    g = cfg.fosmc.gains_interception
    a = simulate(cfg)
    b = simulate(cfg, ('g1', 'g2', 'T_h'), [[g[0], g[1], cfg.strategy.horizon]])
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    with pytest.raises(ValueError, match='lambda4'):
        simulate(cfg, ('lambda4',), [[1.0]])


def _all_kernels():
    out = {}
    for mod in (angles, path, trajectories, transform, ctl, dynamics, driver, velocity_lag, metrics,
                sim, rollout):
        for name, obj in vars(mod).items():
            jitted = isinstance(obj, numba.core.dispatcher.Dispatcher)
            if jitted and obj.py_func.__module__ == mod.__name__:
                out[f'{mod.__name__.rsplit(".", 1)[1]}.{name}'] = obj
    return out


def _draws(rng, cfgs):
    """Random argument tuples for every scalar kernel (200 draws each)."""
    u = rng.uniform
    cps = [pack_controller(c) for c in cfgs]
    tps = [_trajectory_vector(c) for c in cfgs]
    paths = [tp for tp in tps if tp[trajectories.KIND] == trajectories.PATH]
    pv = paths[0][trajectories.PATH_START:]
    t_end = path.path_end_time(pv, 0)
    sps = [pack_strategy(c.strategy) for c in cfgs]
    nan = math.nan
    lps = [np.full(ctl.N_LIMITS, nan), np.array([1.0, 2.0, 3.0, 4.0] + [nan] * 3 + [0.0, nan, nan, 1.0, 1.0]),
           np.array([1.0, 2.0, 3.0, 4.0, 0.0, 6.0, 8.0, 1.0, 0.5, nan, 0.5, 2.0]),
           np.array([1.0, 2.0, 3.0, 4.0, 0.3, nan, 8.0, 0.0, nan, 1.0, 1.0, 0.4])]
    rp = lambda: np.array([u(0.05, 1), u(0.01, .5), u(.5, 50), u(.01, 10), u(-.5, .5), u(0, .1),  # noqa: E731 (a local callable kept short)
                           u(.1, 50)])
    qp = np.array([1.0, 3.0, 4.0, 4.0, 2.0, -math.pi, 3.0, 1.0, -math.pi, 0.5, 2.0])
    a = lambda k=10.0: u(-k, k)  # noqa: E731 (a local callable kept short)
    pick = lambda seq: seq[rng.integers(len(seq))]  # noqa: E731 (a local callable kept short)
    pps = [driver.pack_driver(c.plant, c.sensing, 1e-3) for c in _driver_configs(cfgs[0])]
    dps = [np.array([50.0, 40.0, nan, nan])]
    return {
        'trajectories.unicycle_arc': lambda: (a(), a(), a(), a(), pick([0.0, 1e-13, a()]), u(0, 20)),
        'trajectories._figure_eight': lambda: (tps[2], u(0, 20)),
        'trajectories._unanchored': lambda: (pick(tps), u(-1, 20)),
        'trajectories.rigid_motion': lambda: (a(), a(), a(4), a(), a()),
        'trajectories.reference_state': lambda: (pick(tps), u(-1, 20)),
        'timed.path_state': lambda: (pv, pick([u(-1, t_end + 1), t_end, 0.0, 0.001 * rng.integers(0, 1000)])),
        'timed.path_state_at': lambda: (paths[0], trajectories.PATH_START, u(-1, t_end + 1)),
        'timed.path_end_time': lambda: (paths[0], trajectories.PATH_START),
        'angles.wrap_angle': lambda: (a(1e3),),
        'transform.posture_error': lambda: tuple(a() for _ in range(6)),
        'transform.virtual_reference': lambda: (pick(sps), pick(tps), u(0, 20), a(), a(), a(), a()),
        'transform.desired_orientation': lambda: (int(rng.integers(3)),) + tuple(a() for _ in range(7))
        + (pick([0.0, 0.01, u(0, 20)]),),
        'transform.tracking_error': lambda: (pick(sps), pick(tps), u(0, 20))
        + tuple(a() for _ in range(7)),
        'transform.tracking_error_aim': lambda: (pick(sps), pick(tps), u(0, 20))
        + tuple(a() for _ in range(7)),
        'transform.strategy_aim': lambda: (pick(sps), pick(tps), u(0, 20))
        + tuple(a() for _ in range(6)),
        'transform.virtual_reference_as': lambda: (int(rng.integers(2)), pick(sps), pick(tps),
                                                   u(0, 20), a(), a(), a(), a()),
        'transform.strategy_aim_as': lambda: (int(rng.integers(3)), int(rng.integers(2)), pick(sps),
                                              pick(tps), u(0, 20)) + tuple(a() for _ in range(6)),
        'transform.tracking_error_as': lambda: (int(rng.integers(3)), int(rng.integers(2)),
                                                pick(sps), pick(tps), u(0, 20))
        + tuple(a() for _ in range(7)),
        'controllers.sat': lambda: (a(), u(1e-3, 5)),
        'controllers.saturated': lambda: (a(), a(), a(), a(), pick(lps)),
        'controllers.sliding_surface': lambda: tuple(a() for _ in range(6)),
        'controllers.fosmc': lambda: (pick([a(), -1 / 6]), a(), a(math.pi), a(), a(), pick(cps)),
        'controllers.hptc': lambda: (pick([u(0, 2e-3), 0.001]), pick([a(), 0.0]), a(), a(3), a(),
                                     a(), pick(cps)),
        'controllers.kanayama': lambda: (a(), a(), a(3), a(), a(), pick(cps)),
        'controllers.control': lambda: (u(0, 2e-3), a(), a(), a(3), a(), a(), pick(cps)),
        'controllers._clip': lambda: (a(), pick([nan, u(0, 5)])),
        'controllers._least': lambda: (pick([nan, u(0, 5)]), pick([nan, u(0, 5)])),
        'controllers._saturate': lambda: (a(), a(), pick(lps)),
        'controllers._rate': lambda: (a(), pick([a(), 0.0]), pick([nan, u(0, 5)]),
                                      pick([nan, u(0, 5)]), pick([0.0, 1e-3])),
        'controllers.limit_command': lambda: (pick([a(), nan, math.inf]), a(), a(), a(),
                                              pick([0.0, 1e-3]), pick(lps)),
        'dynamics.perturbation': lambda: (u(0, 6), qp),
        'dynamics.dynamic_controller': lambda: (a(), a(), a(), a(), rp(),
                                                np.array([u(0, 100), u(0, 100), pick([nan, 1.0]), pick([nan, 50.0])])),
        'dynamics.robot_acceleration': lambda: (a(), a(), a(), a(), rp()),
        'dynamics.wheel_speeds': lambda: (a(), a(), rp()),
        'dynamics.plant_step': lambda: tuple(a() for _ in range(9)) + (u(0, 6), 1e-3, rp(), qp),
        'metrics.itse_term': lambda: (u(0, 10), a(), a(), a(), 1e-3),
        'dynamics.inverse_dynamics': lambda: (a(), a(), a(), a(), rp()),
        'driver.hash32': lambda: (int(rng.integers(0, 2**32)),),
        'driver.gauss': lambda: (int(rng.integers(0, 2**31)), int(rng.integers(0, 10**6)),
                                 int(rng.integers(3))),
        'driver.sensed_pose': lambda: (a(), a(), a(3), int(rng.integers(10**5)), pick(pps)),
        'driver.ideal_sensing': lambda: (pick(pps),),
        'driver.delayed_command': lambda: (rng.normal(size=(7, 2)), int(rng.integers(-3, 10**4)),
                                           int(rng.integers(1, 5)), pick(pps)),
        'velocity_lag.lag_segment': lambda: (a(), a(), pick([0.0, u(0, 1)]), pick([nan, u(0, 5)]), 1e-3),
        'velocity_lag.saturate': lambda: (a(), pick([nan, u(0, 5)])),
        'driver.lag_plant_step': lambda: tuple(a() for _ in range(9)) + (u(0, 6), 1e-3, rp(), qp,
                                                                          pick(pps)),
        'driver.driver_step': lambda: tuple(a() for _ in range(9)) + (u(0, 6), 1e-3, rp(), rp(),
                                                                       dps[0], qp, pick(pps)),
        'driver.driver_step_as': lambda: (int(rng.integers(-1, 2)),) + tuple(a() for _ in range(9))
        + (u(0, 6), 1e-3, rp(), rp(), dps[0], qp, pick(pps)),
        'driver.torque_plant_step': lambda: tuple(a() for _ in range(9)) + (u(0, 6), 1e-3, rp(),
                                                                             rp(), dps[0], qp),
        'driver.delays': lambda: (pick(pps),),
        'driver.skid_plant_step': lambda: tuple(a() for _ in range(9)) + (u(0, 6), 1e-3, rp(), qp,
                                                                           pick(pps)),
    }


def _driver_configs(cfg):
    """Plant/sensing variants: the torque model, and velocity_lag with delay, noise, hold."""
    lag = {'plant.model': 'velocity_lag', 'plant.tau_v': 0.05, 'plant.tau_w': 0.02,
           'plant.v_max': 2.0, 'plant.a_max': 3.0, 'plant.delay': 0.003}
    noisy = {'sensing.noise_xy': 0.01, 'sensing.noise_theta': 0.02, 'sensing.seed': 7,
             'sensing.odom_every': 3, 'sensing.control_delay': 2}
    return [cfg, cfg.replace(**lag), cfg.replace(**noisy), cfg.replace(**lag, **noisy),
            cfg.replace(**{'plant.model': 'velocity_lag', 'plant.tau_v': 0.0})]


def _same(x, y):
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)


def test_every_kernel_equals_its_python_function(paper_yaml):
    kinds = [{'scenario.trajectory': tr} for tr in ('circle', 'line', 'figure_eight')] + [
        {'scenario.trajectory': 'path', 'scenario.v_d': 1.0, 'scenario.anchor': 'robot'},
        {'scenario.trajectory': 'circle', 'scenario.anchor': 'robot'}]
    cfgs = [case_config(paper_yaml, c, s, **kind) for (c, s), kind in zip(CASES, kinds * 4)]
    rng = np.random.default_rng(20240601)
    draws = _draws(rng, cfgs)
    kernels = _all_kernels()
    loops = {'metrics._itse', 'simulate._reference_table', 'metrics.accumulate',
             'metrics.accumulate_itse', 'rollout._record', 'driver.drive_interval',
             'driver.drive_interval_as', 'velocity_lag._lag_loop'}
    assert set(kernels) == set(draws) | loops, 'a kernel without a py_func check'
    for name, draw in draws.items():
        fn = kernels[name]
        for _ in range(200):
            args = draw()
            _same(fn(*args), fn.py_func(*args))
    # the loops: drive_interval runs plant steps, _itse sums, _batch runs the rollout
    pps = [driver.pack_driver(c.plant, c.sensing, 2.5e-4) for c in _driver_configs(cfgs[0])]
    for i in range(20):
        s0 = tuple(rng.uniform(-2, 2, 7))
        rp = np.array([0.15, 0.03, 4.5, 3.0, 0.05, 0.01, 4.0])
        args = (1.3, -0.4, rng.normal(size=(9, 2)), 12_000 + i, 4, 4, 3_000_000_000, 250_000, rp,
                1.2 * rp, np.array([50., 50., np.nan, np.nan]),
                np.array([1.0, 3.0, 4.0, 4.0, 2.0, -math.pi, 3.0, 1.0, -math.pi, 0.0, 0.0]),
                pps[i % len(pps)])
        fn = kernels['driver.drive_interval']
        _same(fn(*s0, *args), fn.py_func(*s0, *args))
        # the specialised interval: each model, delay read or not, equals the generic one
        # (energy off: zeros in its place)
        pp = pps[i % len(pps)]
        model, delayed = int(pp[driver.P_MODEL] > 0.5), bool(driver.delays(pp))
        spec = kernels['driver.drive_interval_as']
        for energy in (True, False):
            got = spec(model, delayed, energy, *s0, *args)
            _same(got, spec.py_func(model, delayed, energy, *s0, *args))
            want = fn(*s0, *args)
            _same(got[:11], want[:11])
            _same(got[11:], want[11:] if energy else (0.0,) * 4)
    t = np.sort(rng.uniform(0, 5, 300))
    err = rng.normal(size=(300, 3))
    _same(kernels['metrics._itse'](t, err, 3.0), kernels['metrics._itse'].py_func(t, err, 3.0))
    lag = kernels['velocity_lag._lag_loop']
    u_cmd = np.repeat(rng.uniform(-1, 1, 30), 10)
    outs = [np.zeros(300), np.zeros(300)]
    for fn, out in zip((lag, lag.py_func), outs):
        fn(t, u_cmd, 0.05, 0.03, 0.6, 4.0, 0.1, out)
    _same(*outs)
    _check_batch_py_func(cfgs[:8] + _driver_configs(cfgs[8]))


def _check_batch_py_func(cfgs):
    for cfg in cfgs:
        cfg = cfg.replace(**{'scenario.duration': 0.05})
        path_cfg = cfg.scenario.trajectory == 'path'  # no path.file: a lemniscate's tp
        vec = sim.batch_vectors(cfg.replace(**{'scenario.trajectory': 'line'}) if path_cfg else cfg,
                                ('g1',), [[5.0], [9.0]])
        vec['TP'] = _trajectory_vector(cfg)
        tm = Timing.of(cfg.scenario)
        n_steps, dtc = tm.n_steps, tm.dtc_ns
        ref = np.zeros((n_steps + 1, 5))
        ref_py = np.zeros((n_steps + 1, 5))
        sim._reference_table(vec['TP'], n_steps, dtc, ref)
        sim._reference_table.py_func(vec['TP'], n_steps, dtc, ref_py)
        _same(ref, ref_py)
        outs = []
        spec = rollout.variant_of(vec, True)
        loops = [(spec, 1, False), (spec, 2, False), (spec, 1, True), (rollout.GENERIC, 1, False),
                 (rollout.GENERIC, 2, True)]
        for variant, chunks, python in loops:
            args = sim.batch_arguments(vec, tm, True)
            if python:  # the same loop as plain Python over the compiled kernels
                fn = rollout.rollout_kernel(variant)
                fn.py_func(0, args[0].shape[0], *args)
            else:
                rollout.run_batch(variant, args, chunks)
            outs.append(list(args[10]) + [args[11]])
        for other in outs[1:]:
            for a, b in zip(outs[0], other):
                _same(a, b)


_PLAIN_PYTHON = r'''
import json, sys
import numpy as np
from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from numba.core import config
assert config.DISABLE_JIT
out = {}
for key, over in json.loads(sys.argv[2]).items():
    r = simulate(load_config(sys.argv[1], over))
    out[key] = np.concatenate([r.state.ravel(), r.err.ravel(), r.cmd.ravel(), r.torque.ravel(),
                               r.J_own, r.J_pose])
np.savez(sys.argv[3], **out)
'''


def test_compiled_simulator_equals_plain_python_subprocess(paper_yaml, tmp_path):
    """NUMBA_DISABLE_JIT=1 (in a subprocess only) runs the same scalar functions as Python."""
    cases = {f'{c}-{s}': {**CONTROLLERS[c], **STRATEGIES[s], 'scenario.duration': 0.25}
             for c, s in CASES}
    out = tmp_path / 'py.npz'
    env = {**os.environ, 'NUMBA_DISABLE_JIT': '1'}
    subprocess.run([sys.executable, '-c', _PLAIN_PYTHON, str(paper_yaml), json.dumps(cases), str(out)],
                   env=env, check=True, timeout=120)
    plain = np.load(out)
    for key, over in cases.items():
        r = simulate(load_config(paper_yaml, over))
        jit = np.concatenate([r.state.ravel(), r.err.ravel(), r.cmd.ravel(), r.torque.ravel(),
                              r.J_own, r.J_pose])
        np.testing.assert_allclose(jit, plain[key], rtol=1e-12, atol=1e-12, err_msg=key)

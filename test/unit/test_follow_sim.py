"""Nav2's followers in the batch simulator (core/follow_rollout.py), the path cost
(core/path_cost.py) and ``diffbot tune`` / ``simulate`` of a follower.

The path-cost cases are derived by hand here (a straight line, a robot off it by d, a robot
on it behind the clock); the loop's first commands are checked against direct calls of the
followers' own kernels on the poses the loop recorded.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from diffbot_interception.core import tunables
from diffbot_interception.core.controllers import limit_command, pack_limits
from diffbot_interception.core.followers.from_config import follower_params
from diffbot_interception.core.metrics import itse
from diffbot_interception.core.params import load_config
from diffbot_interception.core.path_cost import path_entry, reference_path, track
from diffbot_interception.core.simulate import cost, simulate
from diffbot_interception.testing.graph import run_diffbot
from diffbot_interception.tools import tuning
from diffbot_interception.tools.simulation import path_measures

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config' / 'paper_circle.yaml'
#: the paper's circle (radius 4 m) at 1 m/s, the robot starting on it, 50 Hz, short
ON_CIRCLE = {'scenario.v_d': 1.0, 'scenario.w_d': 0.25, 'scenario.x0': 4.0, 'scenario.y0': 0.0,
             'scenario.theta0': math.pi / 2, 'scenario.duration': 2.0, 'scenario.dt_control': 0.02,
             'perturbation.enabled': False, 'rpp.desired_linear_vel': 1.0,
             'graceful.v_linear_max': 1.0, 'mppi.vx_max': 1.0, 'mppi.batch_size': 64,
             'mppi.time_steps': 20}


def line_table(v=1.0, dt=0.01, n=501):
    """A reference table (n, 5) driving the x axis at v [m/s] from the origin."""
    t = np.arange(n) * dt
    return np.column_stack([v * t, 0 * t, 0 * t, v + 0 * t, 0 * t]), t


@pytest.fixture(scope='module')
def base():
    return load_config(CONFIG, ON_CIRCLE)


# --- the path cost, by hand ---------------------------------------------------------------

def test_reference_path_thins_to_the_spacing_and_keeps_the_ends():
    ref, _ = line_table()  # 5 m at 1 cm per sample
    path, s = reference_path(ref, 0.05)
    assert path.shape == (101, 3) and path.flags['C_CONTIGUOUS']
    np.testing.assert_allclose(np.diff(s), 0.05, atol=1e-12)
    np.testing.assert_allclose(path[[0, -1], 0], [0.0, 5.0])
    np.testing.assert_allclose(s, path[:, 0], atol=1e-12)


def test_a_robot_off_the_path_by_d_has_cross_track_d_and_its_foot_point_as_progress():
    path, s = reference_path(line_table()[0])
    xy = np.array([[0.0, 0.3], [1.234, -0.3], [2.5, 0.7], [6.0, 0.0]])
    d, sr = track(path, s, xy)
    np.testing.assert_allclose(d, [0.3, 0.3, 0.7, 1.0], atol=1e-12)  # past the end: to the end point
    np.testing.assert_allclose(sr, [0.0, 1.234, 2.5, 5.0], atol=1e-12)


def test_on_the_path_behind_the_pace_pays_its_lag_at_every_step_ahead_of_it_nothing():
    """J_lag = sum_k t_k l_k^2 dt, l_k = max(0, s_r(t_k) - s_k): a robot on the line tau late
    lags by l = v min(t, tau), so J_lag ~ int_0^tau t (v t)^2 dt + int_tau^T t (v tau)^2 dt
    = v^2 (tau^4 / 4 + tau^2 (T^2 - tau^2) / 2); one tau early lags by nothing."""
    ref, t = line_table()
    path, s = reference_path(ref)
    tau, v, w_p, T = 0.2, 1.0, 1.0, 5.0
    xy = np.column_stack([v * np.maximum(t - tau, 0.0), 0 * t])  # the reference's motion, tau late
    e = path_entry(t, xy, ref, path, s, w_p, 0.05)
    assert e['J_cross'] == pytest.approx(0.0, abs=1e-20)
    assert e['progress_deficit'] == pytest.approx(v * tau, abs=1e-9)
    want = v ** 2 * (tau ** 4 / 4 + tau ** 2 * (T ** 2 - tau ** 2) / 2)
    assert e['J_lag'] == pytest.approx(want, rel=0.01)  # left rectangles of 10 ms
    assert e['J_path'] == pytest.approx(w_p * e['J_lag'], rel=1e-12)
    assert path_entry(t, xy, ref, path, s, 3.0, 0.05)['J_path'] == pytest.approx(3.0 * e['J_lag'])
    assert e['time_to_end'] is None  # 0.2 m short of the end at T: not within 0.05 m of it
    e = path_entry(t, xy, ref, path, s, w_p, 0.25)  # within 0.25 m: from 5 - (t - tau) <= 0.25 on
    assert e['time_to_end'] == pytest.approx(5.0 - 0.25 + tau, abs=1e-9)
    assert max(e['cross_track'].values()) < 1e-15
    early = np.column_stack([np.minimum(v * (t + tau), 5.0), 0 * t])  # tau ahead, then at the end
    e = path_entry(t, early, ref, path, s, w_p, 0.05)
    assert e['J_path'] == pytest.approx(0.0, abs=1e-30) and e['J_lag'] == pytest.approx(0.0, abs=1e-30)
    stop = np.column_stack([np.minimum(ref[:, 0], 4.8), 0 * t])  # on pace, stops 0.2 m short
    assert path_entry(t, stop, ref, path, s, w_p, 0.25)['J_lag'] == pytest.approx(0.0, abs=1e-30)
    short = path_entry(t, stop, ref, path, s, w_p, 0.05)['J_lag']  # l = min(t, 4.95) - 4.8 from 4.8 s
    want = 4.875 * 0.15 ** 3 / 3 + 4.975 * 0.15 ** 2 * 0.05  # int t l^2 dt (t ~ its middle)
    assert short == pytest.approx(want, rel=0.15)
    err = np.column_stack([ref[:, 0] - early[:, 0], 0 * t, 0 * t])  # x_e of a robot heading along x
    assert itse(t, err) == pytest.approx((v * tau) ** 2 * (T - tau) ** 2 / 2, rel=0.05)  # ITSE charges it


def test_beside_the_path_on_the_pace_pays_only_the_cross_track_term():
    """d = 0.1 m beside the line at the reference's pace: J_path = sum t d^2 dt ~ d^2 T^2 / 2."""
    ref, t = line_table()
    path, s = reference_path(ref)
    xy = np.column_stack([ref[:, 0], 0.1 + 0 * t])
    e = path_entry(t, xy, ref, path, s, 1.0, 0.05)
    assert e['J_lag'] == pytest.approx(0.0, abs=1e-20)
    assert e['J_path'] == pytest.approx(0.1 ** 2 * float(np.sum(t[:-1] * np.diff(t))), rel=1e-9)


def test_in_loop_J_path_equals_the_recorded_runs(base):
    """A tracking law's cost run (the loop's own sums) against the measures of its record."""
    cfg = base.replace(**{'controller.name': 'kanayama', 'scenario.x0': 4.3, 'scenario.theta0': 1.3})
    J = cost(cfg, (), np.zeros((1, 0)), 'path')
    res = simulate(cfg)
    e = path_measures(cfg, res, int(res.n_valid[0]))
    assert e['cross_track']['max'] >= 0.29
    assert e['saturation_time'] is not None  # the tracking laws' loop counts it too (full measures)
    assert J[0] == pytest.approx(e['J_path'], rel=1e-12, abs=1e-15)
    assert math.isnan(res.J_path[0])  # a record run of a tracking law leaves the loop's sums out


# --- the follower loop --------------------------------------------------------------------

def _replay(cfg, res, steps, step):
    """The commands the follower's kernel gives on the recorded poses, through the limits."""
    lp, dt = pack_limits(cfg.limits), cfg.scenario.dt_control
    out, prev = [], (0.0, 0.0)
    for k in range(steps):
        x, y, th, v, w = res.state[0, k]
        v0, w0, _ = step(x, y, th, v, w, dt)
        prev = limit_command(v0, w0, prev[0], prev[1], dt, lp)[:2]
        out.append(prev)
    return np.array(out)


@pytest.mark.parametrize('name', ['rpp', 'graceful', 'mppi'])
def test_the_loops_first_commands_are_the_kernels_on_the_same_poses(base, name):
    cfg = base.replace(**{'controller.name': name, 'scenario.x0': 4.2, 'scenario.theta0': 1.4,
                          'limits.a_max': 2.0})
    res = simulate(cfg)
    assert not res.diverged[0]
    from diffbot_interception.core.followers.plan_path import plan_path
    from diffbot_interception.core.reference import build_reference, offline_anchor
    from diffbot_interception.core.timebase import Timing, seconds
    # the follower's path is laid out as the controller node does it (J_path's is res.path)
    tp = build_reference(cfg, anchor_pose=offline_anchor(cfg)).tp
    fp, path = follower_params(cfg), plan_path(tp, seconds(Timing.of(cfg.scenario).end_ns))
    if name == 'rpp':
        from diffbot_interception.core.followers.rpp import rpp_state, rpp_step
        st = rpp_state()
        def step(x, y, th, v, w, dt): return rpp_step(x, y, th, v, w, dt, path, fp, st)  # noqa: E306, E704
    elif name == 'graceful':
        from diffbot_interception.core.followers.graceful import graceful_state, graceful_step
        st = graceful_state()
        def step(x, y, th, v, w, dt): return graceful_step(x, y, th, v, w, path, fp, st)  # noqa: E306, E704
    else:
        from diffbot_interception.core.followers.mppi import Mppi
        m = Mppi(fp, cfg.sensing.seed)
        def step(x, y, th, v, w, dt): return m.step(x, y, th, v, w, dt, path)  # noqa: E306, E704
    np.testing.assert_allclose(res.cmd[0, :30], _replay(cfg, res, 30, step), rtol=0, atol=1e-12)
    assert np.abs(res.cmd[0, :30, 0]).max() > 0.1  # it drives


def test_mppi_is_deterministic_for_a_seed_and_the_seed_matters(base):
    cfg = base.replace(**{'controller.name': 'mppi', 'scenario.duration': 0.5})
    a, b = simulate(cfg), simulate(cfg)
    np.testing.assert_array_equal(a.cmd, b.cmd)
    c = simulate(cfg.replace(**{'sensing.seed': 7}))
    assert np.abs(c.cmd - a.cmd).max() > 1e-6


# --- tune and simulate of a follower, end to end ------------------------------------------

def test_tune_on_a_tiny_budget_keeps_or_lowers_the_path_cost_and_writes_a_yaml_that_loads(base, tmp_path):
    cfg = base.replace(**{'controller.name': 'rpp', 'strategy.name': 'reference',
                          'rpp.desired_linear_vel': 0.4})
    bounds = tuning.parse_bounds(None, 'reference', 'rpp')
    assert bounds.names == ('desired_linear_vel', 'lookahead_dist', 'regulated_linear_scaling_min_radius')
    start = cost(cfg, bounds.names, tuning.current_values(cfg, bounds.names)[None, :], 'path')[0]
    out = tuning.run_tune(cfg, bounds, variant='path', seed=1,
                          options=tuning.pso_options(3, swarm=6, max_iterations=3))
    assert out.fun <= start
    assert out.fun < 0.5 * start  # 0.4 m/s against a 1 m/s reference: a faster cruise pays off
    path = tuning.write_params(out.cfg, tmp_path / 'tuned.yaml', ['test'])
    back = load_config(path)
    assert back.controller.name == 'rpp'
    assert back.rpp.desired_linear_vel == pytest.approx(out.values['desired_linear_vel'])
    assert back.rpp.lookahead_dist == pytest.approx(out.values['lookahead_dist'])


@pytest.mark.parametrize('name', ['rpp', 'graceful', 'mppi'])
def test_cli_simulate_runs_each_follower(name, tmp_path):
    sets = [f'{k}={v}' for k, v in ON_CIRCLE.items() if k not in ('scenario.duration', 'perturbation.enabled')]
    proc = run_diffbot('simulate', '--config', CONFIG, '--controller', name, '--strategy', 'interception',
                       '--duration', 1, '--no-perturb', '--no-figures', '--out', tmp_path,
                       '--set', *sets, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert f'reference      {name}' in proc.stdout  # no strategy applies to a follower
    run = json.loads((tmp_path / 'metrics.json').read_text())['runs'][0]
    assert run['controller'] == name and run['strategy'] == 'reference'
    assert run['J_itse_own'] == run['J_itse_pose']
    assert run['path']['cross_track']['max'] < 0.1  # it follows the circle it starts on
    assert run['path']['saturation_time'] is not None  # the follower loop measures it
    assert set(run['gains']) == set(tunables.gain_names(name)) and run['gains']

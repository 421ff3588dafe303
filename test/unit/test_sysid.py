"""Velocity-loop identification (issue 13) against a stand-in driver written here.

The stand-in is its own discretisation of the true system, not the core's: a 1 ms grid
on which the command is sampled, delayed by a shift register, clipped, passed through the
exact zero-order-hold discrete lag y+ = a y + (1 - a) r with a = exp(-h/tau), and rate
clipped per step; the pose integrates the unicycle by cumulative sums.  Odometry is taken
every 10 ms with +-1 ms jitter and seeded Gaussian noise on twist and pose.  The core's
model (velocity_lag) instead solves the continuous lag exactly between breakpoints.
"""
import math
import time

import matplotlib.pyplot as plt
import numpy as np
import pytest

from diffbot_interception.identification import excitation as exc
from diffbot_interception.identification.figure import write_identification_figure
from diffbot_interception.identification.lagfit import nelder_mead
from diffbot_interception.identification.sysid import (
    InsufficientExcitation,
    excitation_ok,
    excitation_profile,
    identification_params,
    identify,
    odometry_stats,
    simulate_lag,
)

H = 1e-3  # [s] stand-in grid
ODOM_DT = 0.01  # [s] 100 Hz odometry
CMD_DT = 0.02  # [s] 50 Hz commands
NOISE = {'v': 0.01, 'w': 0.02, 'xy': 0.002, 'theta': 0.005}  # [m/s, rad/s, m, rad] std
QUIET = {k: 0.0 for k in NOISE}
# per channel (tau [s], delay [s], velocity limit or None, rate limit or None)
FREE = ((0.05, 0.03, None, None), (0.08, 0.03, None, None))
LIMITED = ((0.05, 0.03, 0.4, None), (0.08, 0.03, None, 4.0))
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def standin_velocity(t_cmd, u_cmd, n, truth, timeout=math.inf):
    """One channel of the stand-in on the 1 ms grid: shift register, clip, ZOH lag, rate clip.

    A command older than ``timeout`` [s] counts as zero (a driver's cmd_vel timeout).
    """
    tau, delay, u_max, a_max = truth
    grid = H * np.arange(n)
    k = np.searchsorted(t_cmd, grid, side='right') - 1
    fresh = (k >= 0) & (grid - t_cmd[np.clip(k, 0, None)] <= timeout)
    held = np.where(fresh, u_cmd[np.clip(k, 0, None)], 0.0)
    lag = int(round(delay / H))
    r = np.concatenate([np.zeros(lag), held[:n - lag]])
    if u_max is not None:
        r = np.clip(r, -u_max, u_max)
    a = math.exp(-H / tau)
    out = np.empty(n)
    y = 0.0
    for i in range(n):
        out[i] = y
        nxt = a * y + (1.0 - a) * r[i]
        if a_max is not None:
            nxt = y + min(max(nxt - y, -a_max * H), a_max * H)
        y = nxt
    return out


def standin(t_cmd, v_cmd, w_cmd, truth, noise, seed=0, jitter=True, timeout=math.inf):
    """Odometry of the stand-in robot: dict t, x, y, theta, v, w (and the true v, w)."""
    rng = np.random.default_rng(seed)
    n = int(round((t_cmd[-1] + 0.5) / H)) + 1
    v = standin_velocity(t_cmd, v_cmd, n, truth[0], timeout)
    w = standin_velocity(t_cmd, w_cmd, n, truth[1], timeout)
    th = np.concatenate([[0.0], np.cumsum(w[:-1]) * H])
    x = np.concatenate([[0.0], np.cumsum(v[:-1] * np.cos(th[:-1])) * H])
    y = np.concatenate([[0.0], np.cumsum(v[:-1] * np.sin(th[:-1])) * H])
    k = np.arange(3, n - 2, int(round(ODOM_DT / H)))
    if jitter:
        k = k + rng.integers(-1, 2, size=k.size)
    m = k.size

    def noisy(a, key):
        return a[k] + noise[key] * rng.standard_normal(m)

    return {'t': H * k, 'x': noisy(x, 'xy'), 'y': noisy(y, 'xy'),
            'theta': np.angle(np.exp(1j * noisy(th, 'theta'))), 'v': noisy(v, 'v'),
            'w': noisy(w, 'w'), 'v_true': v[k], 'w_true': w[k]}


def profile(duration, v_max=0.5, w_max=1.5):
    t, v, w = excitation_profile(duration, v_max, w_max, CMD_DT)
    return t + 0.0051, v, w  # commands off the odometry's and the stand-in's grid


def run_identify(cmd, odom, twist=True, **kwargs):
    t, v, w = cmd
    zeros = np.zeros_like(odom['t'])
    return identify(t, v, w, odom['t'], odom['x'], odom['y'], odom['theta'],
                    odom['v'] if twist else None, odom['w'] if twist else zeros, **kwargs)


@pytest.fixture(scope='module')
def clean():
    cmd = profile(30.0)
    return run_identify(cmd, standin(*cmd, FREE, QUIET, jitter=False))


@pytest.fixture(scope='module')
def limited():
    """A 60 s bag at 100 Hz with noise and acting limits; the fit time is printed."""
    cmd = profile(60.0)
    odom = standin(*cmd, LIMITED, NOISE, seed=1)
    run_identify(profile(10.0), standin(*profile(10.0), LIMITED, NOISE))  # numba compile
    start = time.perf_counter()
    ident = run_identify(cmd, odom)
    print(f'\nidentify: 60 s bag at 100 Hz ({odom["t"].size} odometry, {cmd[0].size} '
          f'command samples) fitted in {time.perf_counter() - start:.2f} s')
    return ident


# --- the model ---------------------------------------------------------------------------

def test_simulate_lag_closed_forms_on_nonuniform_times():
    rng = np.random.default_rng(3)
    t = np.sort(np.concatenate([[0.0], rng.uniform(0.0, 1.0, 400)]))
    u = np.where(t >= 0.1, 1.0, 0.0)
    y = simulate_lag(t, u, tau=0.05, delay=0.02)
    t_step = t[np.argmax(t >= 0.1)]
    s = np.clip(t - t_step - 0.02, 0.0, None)
    np.testing.assert_allclose(y, 1.0 - np.exp(-s / 0.05), atol=1e-12)
    # rate limit 4/s: ramp until 1 - y = tau a_max = 0.2 (0.2 s), then the exponential
    y = simulate_lag(t, u, tau=0.05, delay=0.02, a_max=4.0)
    ramp = np.minimum(4.0 * s, 0.8)
    tail = 1.0 - 0.2 * np.exp(-np.clip(s - 0.2, 0.0, None) / 0.05)
    np.testing.assert_allclose(y, np.where(s <= 0.2, ramp, tail), atol=1e-12)
    # velocity saturation: the lag sees 0.6
    y = simulate_lag(t, u, tau=0.05, delay=0.02, u_max=0.6)
    np.testing.assert_allclose(y, 0.6 * (1.0 - np.exp(-s / 0.05)), atol=1e-12)


def test_simulate_lag_equals_the_standin():
    """Both see the command held on the 1 ms grid; only the rate clipping is discretised."""
    t, v, _ = profile(12.0)
    n = int(round((t[-1] + 0.5) / H)) + 1
    grid = H * np.arange(n)
    k = np.searchsorted(t, grid, side='right') - 1
    held = np.where(k >= 0, v[np.clip(k, 0, None)], 0.0)
    for truth, tol in (((0.05, 0.03, None, None), 1e-9), ((0.05, 0.03, 0.4, None), 1e-9),
                       ((0.07, 0.04, 0.4, 1.5), 1.5 * H)):
        fine = standin_velocity(t, v, n, truth)
        assert np.max(np.abs(simulate_lag(grid, held, *truth) - fine)) < tol


@pytest.mark.parametrize('kwargs, word', [
    ({'tau': -0.1}, 'tau'), ({'delay': -1.0}, 'delay'), ({'u_max': 0.0}, 'u_max'),
    ({'a_max': -2.0}, 'a_max'), ({'y0': math.nan}, 'y0')])
def test_simulate_lag_rejects_bad_parameters(kwargs, word):
    args = {'tau': 0.1, 'delay': 0.0} | kwargs
    with pytest.raises(ValueError, match=word):
        simulate_lag([0.0, 1.0], [0.0, 1.0], **args)


def test_simulate_lag_rejects_bad_arrays():
    with pytest.raises(ValueError, match='same shape'):
        simulate_lag([0.0, 1.0], [0.0], 0.1, 0.0)
    with pytest.raises(ValueError, match='finite'):
        simulate_lag([0.0, 1.0], [0.0, math.inf], 0.1, 0.0)
    with pytest.raises(ValueError, match='non-decreasing'):
        simulate_lag([1.0, 0.0], [0.0, 1.0], 0.1, 0.0)


def test_nelder_mead_finds_the_rosenbrock_minimum():
    def rosen(p):
        return (1.0 - p[0]) ** 2 + 100.0 * (p[1] - p[0] ** 2) ** 2
    x, f = nelder_mead(rosen, [-1.2, 1.0], [0.1, 0.1], max_iter=2000, xatol=1e-8)
    np.testing.assert_allclose(x, [1.0, 1.0], atol=1e-5)
    assert f < 1e-10


# --- the fit -----------------------------------------------------------------------------

def test_clean_data_without_limits(clean):
    for fit, (tau, delay, _, _) in zip((clean.v, clean.w), FREE):
        assert fit.tau == pytest.approx(tau, rel=0.05)
        assert abs(fit.delay - delay) < ODOM_DT
        assert math.isnan(fit.u_max) and math.isnan(fit.a_max)  # never limited: not seen
        assert fit.r2 > 0.99
    assert clean.velocity_source == ('twist', 'twist')
    assert any('no velocity saturation seen' in w for w in clean.warnings)


def test_noisy_data_with_acting_limits(limited):
    v, w = limited.v, limited.w
    assert v.tau == pytest.approx(0.05, rel=0.05) and w.tau == pytest.approx(0.08, rel=0.05)
    assert abs(v.delay - 0.03) < ODOM_DT and abs(w.delay - 0.03) < ODOM_DT
    assert v.u_max == pytest.approx(0.4, rel=0.03)  # commands reach 0.5 m/s
    assert w.a_max == pytest.approx(4.0, rel=0.1)
    assert math.isnan(v.a_max) and math.isnan(w.u_max)
    assert v.r2 > 0.9 and w.r2 > 0.9
    assert v.rms == pytest.approx(NOISE['v'], rel=0.2)  # the residual is the noise
    stats = limited.odometry
    assert stats.rate == pytest.approx(100.0, rel=0.01)
    assert stats.noise_xy == pytest.approx(NOISE['xy'], rel=0.15)
    assert stats.noise_theta == pytest.approx(NOISE['theta'], rel=0.15)


def test_velocities_from_the_pose_when_the_twist_is_absent():
    cmd = profile(30.0)
    odom = standin(*cmd, LIMITED, {'v': 0.0, 'w': 0.0, 'xy': 5e-4, 'theta': 1e-3}, seed=2)
    ident = run_identify(cmd, odom, twist=False)
    assert ident.velocity_source == ('pose', 'pose')
    assert sum('differentiated from the pose' in w for w in ident.warnings) == 2
    assert ident.v.tau == pytest.approx(0.05, rel=0.2) and ident.w.tau == pytest.approx(
        0.08, rel=0.2)
    assert abs(ident.v.delay - 0.03) < ODOM_DT and abs(ident.w.delay - 0.03) < ODOM_DT
    assert ident.v.u_max == pytest.approx(0.4, rel=0.05)


def test_commands_sent_on_change_with_a_driver_timeout():
    """Teleop-like: /cmd_vel only when it changes; the driver stops 0.5 s after each one."""
    t, v, w = profile(20.0)
    change = np.concatenate([[True], (np.diff(v) != 0) | (np.diff(w) != 0)])
    t, v, w = t[change], v[change], w[change]
    odom = standin(t, v, w, FREE, NOISE, seed=6, timeout=0.5)
    ident = run_identify((t, v, w), odom, cmd_timeout=0.5)
    assert ident.v.tau == pytest.approx(0.05, rel=0.05) and ident.w.tau == pytest.approx(
        0.08, rel=0.05)
    assert ident.v.r2 > 0.9 and not any('pauses' in x for x in ident.warnings)
    held = run_identify((t, v, w), odom)  # every command taken as held: a poor fit, and said
    assert held.v.r2 < ident.v.r2 - 0.05
    assert any('/cmd_vel pauses for up to' in x and 'cmd_timeout' in x for x in held.warnings)
    with pytest.raises(ValueError, match='cmd_timeout'):
        run_identify((t, v, w), odom, cmd_timeout=-1.0)


def test_epoch_time_stamps_give_the_same_fit():
    cmd = profile(15.0)
    odom = standin(*cmd, LIMITED, NOISE, seed=3)
    near = run_identify(cmd, odom)
    epoch = 1.765e9  # bags stamp in seconds since 1970
    far = run_identify((cmd[0] + epoch, cmd[1], cmd[2]), dict(odom, t=odom['t'] + epoch))
    assert far.t0 == pytest.approx(epoch + cmd[0][0], abs=1e-6)
    for a, b in ((near.v, far.v), (near.w, far.w)):
        assert b.tau == pytest.approx(a.tau, rel=1e-5) and b.delay == pytest.approx(
            a.delay, abs=1e-6)


# --- refusing too little excitation ---------------------------------------------------------

def test_constant_commands_are_refused_with_what_to_drive():
    t = np.arange(0.0, 30.0, CMD_DT)
    ok, reason = excitation_ok(t, np.full(t.size, 0.2), np.zeros(t.size))
    assert not ok and 'constant commands only' in reason
    assert 'drive steps in v of at least 0.1 m/s and in omega of at least 0.3 rad/s' in reason
    small = np.where(np.sin(t) > 0, 0.05, 0.0)
    ok, reason = excitation_ok(t, small, np.zeros(t.size))
    assert not ok and 'v varies by only 0.05 m/s and omega varies by only 0 rad/s' in reason
    odom = standin(t, np.zeros(t.size), np.zeros(t.size), FREE, NOISE)
    with pytest.raises(InsufficientExcitation, match='constant commands only; drive steps'):
        run_identify((t, np.zeros(t.size), np.zeros(t.size)), odom)


def test_short_records_and_no_motion_are_refused():
    t, v, w = profile(30.0)
    short = t < 8.0
    ok, reason = excitation_ok(t[short], v[short], w[short])
    assert not ok and 'span only' in reason and 'for at least 10 s' in reason
    odom = standin(t, v, w, FREE, NOISE)
    still = dict(odom, x=odom['x'] * 0 + 1.0, y=odom['y'] * 0, theta=odom['theta'] * 0,
                 v=odom['v'] - odom['v_true'], w=odom['w'] - odom['w_true'])  # noise only
    with pytest.raises(InsufficientExcitation, match='no motion'):
        run_identify((t, v, w), still)
    late = dict(odom, t=odom['t'] + 100.0)  # odometry recorded after the commands
    with pytest.raises(InsufficientExcitation, match='/odom samples'):
        run_identify((t, v, w), late)


def test_the_profile_passes_the_check():
    assert excitation_ok(*profile(10.0)) == (True, '')


@pytest.mark.parametrize('name, bad', [('t_cmd', [[0.0, 0.0], [0.0, 0.0]]), ('v_cmd', [0.0, 1.0]),
                                       ('theta', None), ('x', 'nan'), ('y', ['a', 'b'])])
def test_identify_names_malformed_input(name, bad):
    t, v, w = profile(12.0)
    odom = standin(t, v, w, FREE, QUIET)
    args = {'t_cmd': t, 'v_cmd': v, 'w_cmd': w, 't_odom': odom['t'], 'x': odom['x'],
            'y': odom['y'], 'theta': odom['theta']}
    args[name] = np.full(odom['t'].size, math.nan) if bad == 'nan' else bad
    with pytest.raises(ValueError, match=name):
        identify(**args)


# --- the excitation profile ------------------------------------------------------------------

def unicycle_end(v, w, dt):
    """Final (x, y, theta) and largest distance from the start of a unicycle driving (v, w)."""
    th = np.concatenate([[0.0], np.cumsum(w[:-1]) * dt])
    x = np.cumsum(v * np.cos(th)) * dt
    y = np.cumsum(v * np.sin(th)) * dt
    return np.array([x[-1], y[-1], th[-1] + w[-1] * dt]), float(np.max(np.hypot(x, y)))


@pytest.mark.parametrize('duration, v_max, w_max, dt', [(60.0, 0.5, 1.5, 0.02),
                                                        (10.0, 0.2, 0.8, 0.05),
                                                        (120.0, 1.0, 3.0, 0.01)])
def test_profile_limits_ends_and_displacement(duration, v_max, w_max, dt):
    t, v, w = excitation_profile(duration, v_max, w_max, dt)
    assert t.size == round(duration / dt) + 1 and t[-1] == pytest.approx(duration)
    assert np.max(np.abs(v)) <= v_max and np.max(np.abs(w)) <= w_max
    assert np.max(np.abs(v)) == pytest.approx(v_max) and np.max(np.abs(w)) == pytest.approx(w_max)
    tail = t > duration - exc.TAIL
    assert np.all(v[tail] == 0.0) and np.all(w[tail] == 0.0)
    assert np.all(v[t < exc.LEAD] == 0.0) and np.all(w[t < exc.LEAD] == 0.0)
    assert not np.any((v != 0.0) & (w != 0.0))  # never turning while driving
    assert excitation_ok(t, v, w)[0]
    end, reach = unicycle_end(v, w, dt)
    assert np.max(np.abs(end)) < 1e-9  # commanded: back where and as it started
    assert reach <= v_max * exc.HOLD_MAX + 1e-9
    n = int(round((t[-1] + 0.5) / H)) + 1
    truth = (0.1, 0.05, None, None)
    # half a grid step early: each command holds exactly dt / H stand-in steps
    lagged = [standin_velocity(t - 0.5 * H, u, n, truth) for u in (v, w)]
    end, reach = unicycle_end(*lagged, H)
    assert math.hypot(end[0], end[1]) < 1e-3 and abs(end[2]) < 1e-6  # lagged: near the start
    assert reach <= v_max * exc.HOLD_MAX


@pytest.mark.parametrize('args, word', [((5.0, 0.5, 1.0, 0.02), 'duration'),
                                        ((20.0, 0.0, 1.0, 0.02), 'v_max'),
                                        ((20.0, 0.5, math.nan, 0.02), 'w_max'),
                                        ((20.0, 0.5, 1.0, 0.2), 'dt'),
                                        ((20.0, 0.5, 1.0, 0.0), 'dt')])
def test_profile_rejects_bad_arguments(args, word):
    with pytest.raises(ValueError, match=f'{word} = .* out of range; allowed'):
        excitation_profile(*args)


# --- odometry and the params -------------------------------------------------------------------

def test_odometry_stats_of_known_noise_and_motion():
    cmd = profile(20.0)
    odom = standin(*cmd, FREE, NOISE, seed=4)
    stats = odometry_stats(odom['t'], odom['x'], odom['y'], odom['theta'])
    assert stats.period == pytest.approx(ODOM_DT, rel=1e-6)
    assert stats.jitter == pytest.approx(H * math.sqrt(4.0 / 3.0), rel=0.1)  # +-1 ms each end
    assert stats.noise_x == pytest.approx(NOISE['xy'], rel=0.15)
    assert stats.noise_theta == pytest.approx(NOISE['theta'], rel=0.15)
    clean = standin(*cmd, FREE, QUIET, seed=4)
    stats = odometry_stats(clean['t'], clean['x'], clean['y'], clean['theta'])
    assert stats.noise_xy < 1e-4
    assert np.median(np.abs(stats.v - clean['v_true'])) < 0.01
    assert np.median(np.abs(stats.w - clean['w_true'])) < 0.02


def test_identification_params(limited):
    p = identification_params(limited, margin=0.8)
    assert p['plant.model'] == 'velocity_lag'
    assert p['plant.tau_v'] == limited.v.tau and p['plant.tau_w'] == limited.w.tau
    assert p['plant.delay'] == max(limited.v.delay, limited.w.delay)
    assert p['plant.v_max'] == limited.v.u_max and p['plant.alpha_max'] == limited.w.a_max
    assert math.isnan(p['plant.w_max']) and math.isnan(p['plant.a_max'])
    assert p['scenario.dt_control'] == 0.01
    assert p['limits.v_max'] == pytest.approx(0.8 * 0.4, rel=0.03)
    assert p['limits.alpha_max'] == pytest.approx(0.8 * 4.0, rel=0.1)
    assert p['limits.w_max'] == pytest.approx(0.8 * 1.5, rel=0.02)  # not seen: tested range
    assert p['sensing.noise_xy'] == limited.odometry.noise_xy
    assert all(isinstance(k, str) and k.count('.') == 1 for k in p)
    assert all(type(x) in (str, float) for x in p.values())  # plain values: YAML-safe
    with pytest.raises(ValueError, match='margin'):
        identification_params(limited, margin=1.5)


def test_identification_figure(limited, tmp_path):
    before = plt.get_fignums()
    path = write_identification_figure(limited, tmp_path / 'fit.png', title='stand-in')
    assert plt.get_fignums() == before
    data = path.read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > 10000
    model = limited.model_response()
    m = np.isfinite(limited.y[:, 0])
    assert np.sqrt(np.mean((model[m, 0] - limited.y[m, 0]) ** 2)) == pytest.approx(
        limited.v.rms, rel=1e-9)

"""Offline: the identified model against a stand-in base's deploy bags (issue 22 item 4).

Reads a run directory of test/graph/test_identify_bases_graph.py (kept with ``pytest
--basetemp DIR``: tuned.yaml, tuned/bag, profile/bag) and prints, per deploy run:

- the commands' means over the circle (after 3 s), the measured velocities, the identified
  model's open-loop response to the same commands (core.velocity_lag.simulate_lag with the
  fitted gains) and the stand-in's own (testing.standin_bases.simulate_offline): how far the
  model's steady turn is from the robot's;
- the path error (largest over the last half, mean) from the bag, and the closed loop of the
  same gains simulated on the identified model, on the model with the omega gain the robot
  showed on the circle, each with and without the steady-error term;
- the floor that odometry noise puts under the bag's largest path error (the noise's
  expected largest value over the samples).

    PYTHONPATH=. .venv/bin/python benchmarks/bench_skid_model.py RUN_DIR [--odom /husky/odom]
"""
import argparse
import os
import pathlib

import numpy as np

from diffbot_interception.core.params import load_config
from diffbot_interception.core.paths.timed import path_error
from diffbot_interception.core.simulate import simulate
from diffbot_interception.core.skid_lag import simulate_skid
from diffbot_interception.core.velocity_lag import simulate_lag
from diffbot_interception.testing import standin_bases
from diffbot_interception.testing.robotgraph import decoded


def _stamp(m):
    return m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec


def channels(bag, cmd_topic, odom_topic):
    """(t, v, w) of the commands and of the odometry's twist."""
    cmd = [m for _, m in decoded(bag, cmd_topic)]
    odom = [m for _, m in decoded(bag, odom_topic)]
    c = np.array([(_stamp(m), m.twist.linear.x, m.twist.angular.z) for m in cmd])
    o = np.array([(_stamp(m), m.twist.twist.linear.x, m.twist.twist.angular.z) for m in odom])
    return c, o


def model_response(c, t_out, plant):
    """The identified lag's (v, w) at t_out under the held commands c."""
    t = np.concatenate([c[:, 0], t_out])
    order = np.argsort(t, kind='stable')
    idx = np.maximum(np.searchsorted(c[:, 0], t, side='right') - 1, 0)
    t, uv, uw = t[order], c[idx, 1][order], c[idx, 2][order]
    if plant.model == 'skid_lag':
        v, w = simulate_skid(t, uv, uw, {
            'k_v': plant.k_v, 'k_w': plant.k_w, 'k_vw': plant.k_vw, 'k_wv': plant.k_wv,
            'k_s': plant.k_slip, 'tau_v': plant.tau_v, 'tau_w': plant.tau_w,
            'tau_s': plant.tau_slip, 'delay': plant.delay})
        return np.interp(t_out, t, v), np.interp(t_out, t, w)
    v = simulate_lag(t, plant.k_v * uv, plant.tau_v, plant.delay)
    w = simulate_lag(t, plant.k_w * uw, plant.tau_w, plant.delay)
    return np.interp(t_out, t, v), np.interp(t_out, t, w)


def last_half(ref_xy, t_ref, t_pts, pts, duration):
    """The path error [m] of the points in the run's last duration / 2 [s] (as the test)."""
    half = t_ref[-1] - 0.5 * duration
    sel = (t_pts >= half) & (t_pts <= t_ref[-1])
    return path_error(ref_xy, pts[sel])


def bag_error(bag, odom_topic, duration):
    """The path error [m] of the bag's odometry over the last half (the test's measure)."""
    def poses(topic):
        return np.array([(_stamp(m), m.pose.pose.position.x, m.pose.pose.position.y)
                         for _, m in decoded(bag, topic)])
    ref, odom = poses('/reference'), poses(odom_topic)
    return last_half(ref[:, 1:], ref[:, 0], odom[:, 0], odom[:, 1:], duration)


def simulated_error(cfg, **overrides):
    """The path error [m] over the last half of cfg's closed loop, simulated (true pose)."""
    r = simulate(cfg.replace(**overrides))
    n = int(r.n_valid[0])
    return last_half(r.reference(0)[:, :2], r.t, r.t[:n], r.state[0, :n, :2],
                     cfg.scenario.duration)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('run_dir', type=pathlib.Path)
    p.add_argument('--kind', default='skid', choices=sorted(standin_bases.BASES))
    p.add_argument('--cmd', default='/husky/cmd_vel')
    p.add_argument('--odom', default='/husky/odom')
    a = p.parse_args()
    print(f'load average {os.getloadavg()[0]:.2f}')
    cfg = load_config(a.run_dir / 'tuned.yaml')
    pl = cfg.plant
    print(f'identified: k_v {pl.k_v:.3f}, k_w {pl.k_w:.3f}, tau_v {1e3 * pl.tau_v:.1f} ms, '
          f'tau_w {1e3 * pl.tau_w:.1f} ms, delay {1e3 * pl.delay:.1f} ms')
    w_ratio = []
    for run in ('tuned', 'profile'):
        c, o = channels(a.run_dir / run / 'bag', a.cmd, a.odom)
        t0 = c[0, 0]
        sel_c, sel_o = c[:, 0] > t0 + 3.0, (o[:, 0] > t0 + 3.0) & (o[:, 0] < c[-1, 0])
        mv, mw = model_response(c, o[:, 0], pl)
        off = standin_bases.simulate_offline(a.kind, c[:, 0] - t0, c[:, 1], c[:, 2], seed=3)
        s_off = (off['t'] > 3.0) & (off['t'] < c[-1, 0] - t0)
        uv, uw = c[sel_c, 1].mean(), c[sel_c, 2].mean()
        w_ratio.append(o[sel_o, 2].mean() / uw)
        print(f'{run}: command v {uv:.4f} m/s, w {uw:.4f} rad/s')
        for name, v, w in (('measured', o[sel_o, 1], o[sel_o, 2]),
                           ('model (open loop)', mv[sel_o], mw[sel_o]),
                           ('stand-in offline', off['v'][s_off], off['w'][s_off])):
            print(f'  {name:18s} v {v.mean():.4f} m/s ({v.mean() / uv:.3f} x), '
                  f'w {w.mean():.4f} rad/s ({w.mean() / uw:.3f} x)')
    k_circle = w_ratio[0]  # the omega gain the robot showed on the tuned run's circle
    profile = load_config(a.run_dir / 'profile.yaml') if (a.run_dir / 'profile.yaml').exists() \
        else None
    gains = {'tuned': {}, 'profile': {}}
    if profile is None:
        from diffbot_interception.core.params import default_config_path
        profile = load_config(default_config_path('real_robot.yaml'))
    gains['profile'] = {'fosmc.gains.interception': list(profile.fosmc.gains_interception),
                        'strategy.horizon': profile.strategy.horizon}
    term = {'controller.ki_v': cfg.controller.ki_v, 'controller.ki_w': cfg.controller.ki_w}
    off = {'controller.ki_v': 0.0, 'controller.ki_w': 0.0}
    on = term if any(term.values()) else {'controller.ki_v': 2.0, 'controller.ki_w': 4.0}
    print(f'path error over the last half, max / mean [mm] (steady-error term {on})')
    for run in ('tuned', 'profile'):
        e = bag_error(a.run_dir / run / 'bag', a.odom, cfg.scenario.duration)
        row = [f'bag {1e3 * e.max():.2f} / {1e3 * e.mean():.2f}']
        variants = (('model', pl.k_w),) if pl.model == 'skid_lag' else (
            ('model', pl.k_w), (f'model k_w {k_circle:.3f}', k_circle))
        for label, kw in variants:
            for tl, t in (('off', off), ('on', on)):
                e = simulated_error(cfg, **gains[run], **t, **{'plant.k_w': kw})
                row.append(f'{label} term {tl} {1e3 * e.max():.2f} / {1e3 * e.mean():.2f}')
        print(f'  {run:8s}' + '; '.join(row))
    n = int(round(0.5 * cfg.scenario.duration * standin_bases.ODOM_RATE))
    sigma = standin_bases.NOISE['xy']
    floor = sigma * np.sqrt(2.0 * np.log(n))
    print(f'odometry noise {1e3 * sigma:.1f} mm per axis: its largest of {n} samples across the '
          f'path is about {1e3 * floor:.1f} mm (roughly what noise alone adds to a bag maximum)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

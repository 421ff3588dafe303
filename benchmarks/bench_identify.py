"""Benchmark of velocity-loop identification (issue 13): wall time of ``identify``.

Target on the 2-core reference machine: fitting a 60 s bag with 100 Hz odometry (50 Hz
commands, both channels, limits acting) well under 10 s wall.  The process's CPU time is
printed beside it: on a shared machine the wall time also counts others' load.  Also: a
300 s bag, a 60 s bag without twist (velocities from the pose), and the whole
``diffbot identify`` command on a 60 s bag written to disk.  The data come from
the core's own model (simulate_lag, with noise): this measures speed, not accuracy, which
test/test_sysid.py checks against an independent stand-in.  The model's compiled loop is
loaded (or compiled) once before timing.

    python benchmarks/bench_identify.py          # prints a table, returns the rows
"""
from __future__ import annotations

import sys
import time

import numpy as np

TARGET = 10.0  # [s] the "well under" bound for a 60 s bag at 100 Hz
TRUTH = {'v': (0.05, 0.03, 0.4, None), 'w': (0.08, 0.03, None, 4.0)}  # tau, delay, limits
NOISE = {'v': 0.01, 'w': 0.02, 'xy': 0.002, 'theta': 0.005}


def _row(name, value, unit, target=None) -> dict:
    meets = None if target is None else value <= target
    return {'name': name, 'value': float(value), 'unit': unit, 'target': target, 'meets': meets}


def synthetic_bag(duration, seed=0):
    """(t_cmd, v_cmd, w_cmd, t_odom, x, y, theta, v_odom, w_odom) of a noisy 100 Hz robot."""
    from diffbot_interception.identification.sysid import excitation_profile, simulate_lag
    rng = np.random.default_rng(seed)
    t_cmd, v_cmd, w_cmd = excitation_profile(duration, 0.5, 1.5, 0.02)
    t_cmd = t_cmd + 0.005
    t_odom = np.arange(0.003, t_cmd[-1] + 0.3, 0.01)
    t_all = np.union1d(t_cmd, t_odom)
    at = np.searchsorted(t_all, t_odom)
    held = np.searchsorted(t_cmd, t_all, side='right') - 1
    v, w = (simulate_lag(t_all, np.where(held >= 0, u[np.clip(held, 0, None)], 0.0), *TRUTH[c])[at]
            for c, u in (('v', v_cmd), ('w', w_cmd)))
    dt = np.diff(t_odom, prepend=t_odom[0])
    theta = np.cumsum(w * dt)
    x, y = np.cumsum(v * np.cos(theta) * dt), np.cumsum(v * np.sin(theta) * dt)
    n = t_odom.size

    def noisy(a, key):
        return a + NOISE[key] * rng.standard_normal(n)

    return (t_cmd, v_cmd, w_cmd, t_odom, noisy(x, 'xy'), noisy(y, 'xy'), noisy(theta, 'theta'),
            noisy(v, 'v'), noisy(w, 'w'))


def _timed(bag):
    """(wall [s], CPU of this process [s], Identification) of one identify call."""
    from diffbot_interception.identification.sysid import identify
    start, cpu = time.perf_counter(), time.process_time()
    ident = identify(*bag)
    return time.perf_counter() - start, time.process_time() - cpu, ident


def write_bag(path, bag, t0_ns=1_765_000_000_000_000_000) -> None:
    """A bag directory of a synthetic_bag: TwistStamped /cmd_vel, Odometry /odom (epoch stamps)."""
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry

    from diffbot_interception.bag.writer import BagWriter
    from diffbot_interception.wire.messages import fill_pose_twist, set_stamp
    t_cmd, v_cmd, w_cmd, t_odom, *odom = bag
    with BagWriter(path) as writer:
        for t, v, w in zip(t_cmd, v_cmd, w_cmd):
            msg = TwistStamped()
            set_stamp(msg.header, t0_ns + int(t * 1e9), 'base_link')
            msg.twist.linear.x, msg.twist.angular.z = float(v), float(w)
            writer.write_msg('/cmd_vel', msg, t0_ns + int(t * 1e9) + 1_000_000)
        for i, t in enumerate(t_odom):
            msg = Odometry()
            set_stamp(msg.header, t0_ns + int(t * 1e9), 'odom')
            fill_pose_twist(msg, *(a[i] for a in odom))
            writer.write_msg('/odom', msg, t0_ns + int(t * 1e9) + 2_000_000)


def _cli_wall(duration) -> float:
    """Wall time [s] of ``diffbot identify`` (a subprocess: start, read, fit, figure, file)."""
    import subprocess
    import tempfile
    from pathlib import Path
    with tempfile.TemporaryDirectory() as tmp:
        write_bag(Path(tmp) / 'bag', synthetic_bag(duration))
        start = time.perf_counter()
        subprocess.run([sys.executable, '-m', 'diffbot_interception.tools.cli', 'identify',
                        str(Path(tmp) / 'bag'), '--out', str(Path(tmp) / 'robot.yaml')],
                       check=True, capture_output=True, timeout=300)
        return time.perf_counter() - start


def run() -> list:
    """All rows ``{"name", "value", "unit", "target", "meets"}``, also printed."""
    warm, _, _ = _timed(synthetic_bag(10.0))
    rows = [_row('identify warm-up (10 s bag; compile or cache load)', warm, 's')]
    for duration, twist in ((60.0, True), (300.0, True), (60.0, False)):
        bag = synthetic_bag(duration)
        if not twist:
            bag = bag[:7] + (None, None)
        wall, cpu, ident = _timed(bag)
        label = f'identify {duration:g} s bag, 100 Hz odometry, ' + (
            'twist' if twist else 'velocities from the pose')
        rows += [_row(f'{label}: wall', wall, 's', TARGET if duration == 60.0 else None),
                 _row(f'{label}: CPU of this process', cpu, 's'),
                 _row(f'{label}: tau_v error', 100 * (ident.v.tau / TRUTH['v'][0] - 1), '%'),
                 _row(f'{label}: tau_w error', 100 * (ident.w.tau / TRUTH['w'][0] - 1), '%')]
    rows.append(_row('diffbot identify 60 s bag (subprocess: read, fit, figure, params file): '
                     'wall', _cli_wall(60.0), 's'))
    width = max(len(r['name']) for r in rows)
    for r in rows:
        target = '' if r['target'] is None else f'target <= {r["target"]:g}'
        verdict = '' if r['meets'] is None else ('meets' if r['meets'] else 'MISSES')
        print(f'{r["name"]:<{width}}  {r["value"]:>10.4g} {r["unit"]:<4} {target:<14} {verdict}',
              flush=True)
    return rows


if __name__ == '__main__':
    results = run()
    sys.exit(0 if all(r['meets'] is not False for r in results) else 1)

"""Nav2's followers in the batch simulator: compile time (cold / warm) and simulations per second.

Each follower's loop (core/follow_rollout.py) is compiled in a fresh subprocess with an
empty ``NUMBA_CACHE_DIR`` (cold) and again loading that cache (warm): the first ``cost()``
call of each, and the one after (the run time).  Throughput: one batch of ``N_RUNS`` runs
of the paper's circle (radius 4 m) at 1 m/s with the robot starting on it, PSO's cost mode
(J_path), on numba's thread count; RPP and Graceful at 1 kHz for 10 s, MPPI at 50 Hz (Nav2's
1,000 samples x 56 steps) for 10 s.  Also the default ``diffbot simulate``'s first post-hoc
path measure (core.path_cost.track), whose compile is the one new kernel a tracking-law run
pays.  Prints a table with the load average.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
N_RUNS = 100
ON_CIRCLE = {'scenario.v_d': 1.0, 'scenario.w_d': 0.25, 'scenario.x0': 4.0, 'scenario.y0': 0.0,
             'scenario.theta0': 1.5707963267948966, 'perturbation.enabled': False,
             'rpp.desired_linear_vel': 1.0, 'graceful.v_linear_max': 1.0, 'mppi.vx_max': 1.0}
RATE = {'rpp': 0.001, 'graceful': 0.001, 'mppi': 0.02}

_CHILD = r'''
import json, sys, time
import numpy as np
from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import cost
name, n, over = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3])
cfg = load_config(sys.argv[4], over)
out = {}
if name == 'track':
    from diffbot_interception.core.path_cost import reference_path, track
    ref = np.column_stack([np.linspace(0, 10, 10001), np.zeros((10001, 4))])
    p, s = reference_path(ref)
    t0 = time.perf_counter(); track(p, s, ref[:, :2]); out['first'] = time.perf_counter() - t0
    t0 = time.perf_counter(); track(p, s, ref[:, :2]); out['second'] = time.perf_counter() - t0
else:
    cfg = cfg.replace(**{'controller.name': name, 'strategy.name': 'reference'})
    x = np.zeros((1, 0))
    t0 = time.perf_counter(); cost(cfg, (), x, 'path'); out['first'] = time.perf_counter() - t0
    t0 = time.perf_counter(); cost(cfg, (), x, 'path'); out['second'] = time.perf_counter() - t0
    X = np.zeros((n, 0))
    t0 = time.perf_counter(); J = cost(cfg, (), X, 'path'); out['batch'] = time.perf_counter() - t0
    out['J'] = float(J[0])
print(json.dumps(out))
'''


def _child(name: str, cache: str, n: int = 1) -> dict:
    over = dict(ON_CIRCLE, **{'scenario.dt_control': RATE.get(name, 0.001), 'scenario.duration': 10.0})
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, '-c', _CHILD, name, str(n), json.dumps(over),
                           str(REPO / 'config' / 'paper_circle.yaml')],
                          capture_output=True, text=True, env=env, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run() -> list[dict]:
    rows = []
    for name in ('track', 'rpp', 'graceful', 'mppi'):
        with tempfile.TemporaryDirectory() as cache:
            cold = _child(name, cache)
            warm = _child(name, cache, N_RUNS if name != 'track' else 1)
        rows.append({'name': f'{name}: first call, cold cache', 'value': cold['first'], 'unit': 's'})
        rows.append({'name': f'{name}: first call, warm cache', 'value': warm['first'], 'unit': 's'})
        if name != 'track':
            rows.append({'name': f'{name}: batch of {N_RUNS} x 10 s', 'value': warm['batch'], 'unit': 's'})
            rows.append({'name': f'{name}: simulations per second', 'value': N_RUNS / warm['batch'],
                         'unit': 'sims/s'})
    # run_all's entries carry a target and a verdict; these figures have neither (they
    # failed run_all's check, so make bench printed an error in their place)
    return [dict(r, target=None, meets=None) for r in rows]


if __name__ == '__main__':
    print(f'load average before: {os.getloadavg()}')
    for r in run():
        print(f'{r["name"]:<40} {r["value"]:>10.3f} {r["unit"]}')
    print(f'load average after: {os.getloadavg()}')

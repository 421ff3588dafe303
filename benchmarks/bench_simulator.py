"""Batch simulator throughput in robot-steps per second (one plant step of one robot).

Paper scenario (config/paper_circle.yaml: circle (29), perturbation (30), FOSMC with the
interception strategy), dt_plant = dt_control = 1 ms, T = 10 s, cost mode
(``record=False``, as PSO calls it), for n = 1, 30 and 300 gain vectors.  Compile time
is measured apart, in fresh subprocesses: cold (empty ``NUMBA_CACHE_DIR``) and loading
from numba's on-disk cache.  The baseline is the same scalar functions as plain Python
(``NUMBA_DISABLE_JIT=1`` in a subprocess, n = 1, a shorter run, scaled per robot-step).
What each feature costs when on (:data:`FEATURES`) is timed against the base case in
round-robin rounds of one process, so the ratios hold under a shared machine's load.

``run()`` returns ``[{"name", "value", "unit", "target", "meets"}, ...]``; run as a
script it prints them as a table.  Target: >= 30 million robot-steps/s at n = 300 on the
2 cores (issue 25 item 4).  The one-thread figure is also given per CPU-second, which
other work on the machine disturbs less than wall time.
"""
from __future__ import annotations

import functools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
PAPER_YAML = REPO / 'config' / 'paper_circle.yaml'
TARGET_N300 = 30e6  # robot-steps/s on the 2-core machine (issue 25 item 4; issue 2 asked 2e7)
SIZES = (1, 30, 300)
NAMES = ('g1', 'g2')

# Child process: time the first and a second cost() call in a fresh interpreter.  The
# first includes numba's compile (or cache load); the second is the warm run time.
_FIRST_CALL = r'''
import json, sys, time
t0 = time.perf_counter()
import numpy as np
from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import cost
t1 = time.perf_counter()
cfg = load_config(sys.argv[1], json.loads(sys.argv[2]))
X = np.array([[13.1741, 32.7398]])
t2 = time.perf_counter()
cost(cfg, ('g1', 'g2'), X)
t3 = time.perf_counter()
times = []
for _ in range(int(sys.argv[3])):
    a = time.perf_counter()
    cost(cfg, ('g1', 'g2'), X)
    times.append(time.perf_counter() - a)
print(json.dumps({'import': t1 - t0, 'first': t3 - t2, 'warm': sorted(times)[len(times) // 2]}))
'''


def _gains(n: int) -> np.ndarray:
    """n gain vectors around Table 3's (as a PSO swarm would be), seeded."""
    rng = np.random.default_rng(0)
    return np.array([13.1741, 32.7398]) * rng.uniform(0.5, 1.5, (n, 2))


def _config(duration: float = 10.0):
    from diffbot_interception.core.params import load_config
    return load_config(PAPER_YAML, {'scenario.duration': duration,
                                    'scenario.dt_control': 1e-3, 'scenario.dt_plant': 1e-3})


def _robot_steps(cfg, n: int) -> int:
    return n * int(round(cfg.scenario.duration / cfg.scenario.dt_plant))


def _median_time(fn, reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _child(env_extra: dict, overrides: dict, reps: int) -> dict:
    env = {**os.environ, **env_extra}
    out = subprocess.run([sys.executable, '-c', _FIRST_CALL, str(PAPER_YAML), json.dumps(overrides),
                          str(reps)], env=env, capture_output=True, text=True, check=True, timeout=900)
    return json.loads(out.stdout.strip().splitlines()[-1])


def entry(name, value, unit, target=None):
    """One benchmark figure; ``target`` is a lower bound, ``meets`` None without one."""
    meets = None if target is None else bool(value >= target)
    return {'name': name, 'value': float(value), 'unit': unit, 'target': target, 'meets': meets}


def measure_throughput(reps=None) -> dict:
    """{n: robot-steps/s} in this process (warm, cache-loaded kernels), median of reps."""
    from diffbot_interception.core.simulate import cost
    cfg = _config()
    X = _gains(max(SIZES))
    cost(cfg, NAMES, X[:2])  # compile or load from the cache, start the thread pool
    reps = reps or {1: 25, 30: 11, 300: 7}
    return {n: _robot_steps(cfg, n) / _median_time(lambda: cost(cfg, NAMES, X[:n]), reps[n])  # noqa: B023 (called within this iteration)
            for n in SIZES}


def measure_single_thread(n: int = 300, reps: int = 3) -> float:
    """(robot-steps/s, robot-steps per CPU-second) at n with numba's pool limited to one
    thread (the parallel speed-up), medians of ``reps``."""
    import numba

    from diffbot_interception.core.simulate import cost
    cfg, X = _config(), _gains(n)
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        t = _median_time(lambda: cost(cfg, NAMES, X), reps)
        cpu = []
        for _ in range(reps):
            c0 = time.process_time()
            cost(cfg, NAMES, X)
            cpu.append(time.process_time() - c0)
    finally:
        numba.set_num_threads(before)
    return _robot_steps(cfg, n) / t, _robot_steps(cfg, n) / statistics.median(cpu)


#: what each feature costs when on: overrides of the paper scenario (cost mode unless
#: measures='all'), timed against the base case in the same rounds
FEATURES = {
    'base': ({}, 'cost'),
    'in_loop_metrics_and_energy': ({}, 'all'),
    'sensing_noise': ({'sensing.noise_xy': 0.01, 'sensing.noise_theta': 0.01}, 'cost'),
    'odometry_hold': ({'sensing.odom_every': 2}, 'cost'),
    'command_delay': ({'plant.delay': 0.003}, 'cost'),
    'velocity_lag_plant': ({'plant.model': 'velocity_lag'}, 'cost'),
    'trajectory_prediction': ({'strategy.prediction': 'trajectory'}, 'cost'),
    'envelope': ({'limits.v_max': 8.0, 'limits.w_max': 12.0, 'limits.a_max': 200.0,
                  'limits.alpha_max': 400.0}, 'cost'),
}


def measure_feature_costs(n: int = 300, duration: float = 2.0, rounds: int = 5) -> dict:
    """{case: (robot-steps/s, ratio to base)} at n on numba's threads, medians of ``rounds``
    round-robin rounds (every case once per round, so load changes hit all alike); the
    case 'generic' is the base batch through the loop with every dispatch at run time."""
    import numba

    from diffbot_interception.core import rollout
    from diffbot_interception.core.simulate import Timing, batch_arguments, batch_vectors, simulate_vectors
    X = _gains(n)
    runs = {}
    for case, (over, measures) in FEATURES.items():
        cfg = _config(duration).replace(**over)
        vec, timing = batch_vectors(cfg, NAMES, X), Timing.of(cfg.scenario)
        runs[case] = functools.partial(simulate_vectors, vec, timing, False, measures=measures)
        if case == 'base':
            runs['generic'] = lambda v=vec, tm=timing: rollout.run_batch(
                rollout.GENERIC, batch_arguments(v, tm, False), numba.get_num_threads())
    times = {case: [] for case in runs}
    for fn in runs.values():
        fn()  # compile or load every variant first
    for _ in range(rounds):
        for case, fn in runs.items():
            t0 = time.perf_counter()
            fn()
            times[case].append(time.perf_counter() - t0)
    steps = _robot_steps(_config(duration), n)
    base = statistics.median(times['base'])
    return {case: (steps / statistics.median(ts), statistics.median(ts) / base,
                   steps / max(ts), steps / min(ts)) for case, ts in times.items()}


def measure_compile() -> dict:
    """Cold compile and cache-load times of the first cost() call, in fresh processes."""
    over = {'scenario.duration': 10.0}
    with tempfile.TemporaryDirectory(prefix='numba-cache-') as cache:
        cold = _child({'NUMBA_CACHE_DIR': cache}, over, 3)
        cached = _child({'NUMBA_CACHE_DIR': cache}, over, 3)
    return {'cold': cold['first'] - cold['warm'], 'cached': cached['first'] - cached['warm'],
            'import': cached['import']}


def measure_plain_python(duration: float = 0.5) -> float:
    """robot-steps/s of the same functions as plain Python (n = 1, a short run)."""
    over = {'scenario.duration': duration, 'scenario.dt_control': 1e-3, 'scenario.dt_plant': 1e-3}
    res = _child({'NUMBA_DISABLE_JIT': '1'}, over, 3)
    return int(round(duration / 1e-3)) / res['warm']


def run() -> list[dict]:
    import numba
    load = os.getloadavg()[0]  # other sessions may share the two cores
    thr = measure_throughput()
    single, single_cpu = measure_single_thread()
    comp = measure_compile()
    plain = measure_plain_python()
    features = measure_feature_costs(rounds=3)
    out = [entry(f'simulator.throughput.n{n}', thr[n], 'robot-steps/s',
                 TARGET_N300 if n == 300 else None) for n in SIZES]
    out += [
        entry('simulator.throughput.n300.one_thread', single, 'robot-steps/s'),
        entry('simulator.throughput.n300.one_thread_cpu', single_cpu, 'robot-steps per CPU-second'),
        entry('simulator.parallel_speedup.n300', thr[300] / single,
              f'x on {numba.get_num_threads()} threads ({numba.threading_layer()})'),
        entry('simulator.plain_python.n1', plain, 'robot-steps/s'),
        entry('simulator.speedup_vs_python.n1', thr[1] / plain, 'x'),
        entry('simulator.speedup_vs_python.n300', thr[300] / plain, 'x'),
        entry('simulator.compile.cold', comp['cold'], 's'),
        entry('simulator.compile.cached_load', comp['cached'], 's'),
        entry('simulator.import', comp['import'], 's'),
        entry('machine.load_average_1min', load, 'runnable processes at start'),
    ]
    for case, (rate, ratio, lo, hi) in features.items():  # ratios within the same rounds
        out.append(entry(f'simulator.feature.{case}.n300', rate,
                         f'robot-steps/s (median of 3 rounds, range {lo:.3g}-{hi:.3g}; '
                         f'time x{ratio:.2f} of base)'))
    out.append(entry('machine.load_average_1min.end', os.getloadavg()[0], 'runnable processes at end'))
    return out


if __name__ == '__main__':
    from run_all import format_table  # the one table of every benchmark
    print(format_table(run()))

"""Study throughput: local simulations per second, a 10,000-simulation study, Dask overhead.

The study: the paper scenario (10 s at dt_control = dt_plant = 1 ms, perturbation on),
interception+FOSMC and reference+FOSMC over 5,000 paired draws of the perturbation
amplitude and the mass mismatch = 10,000 simulations in chunks of 250.
- local: the chunks in this process through the batch simulator (all numba threads);
  ``sims/s`` and the wall time of the whole study as a user runs it (``diffbot study
  --no-figures`` in a fresh process: start-up, cache load, summary and CIs included).
- Dask: the same chunks on a LocalCluster of 2 (and of 1) worker processes, one thread
  each (started before timing; the first chunk of each worker loads numba's cache).
  Overhead = t(2 workers) / t(local) - 1; speed-up = t(1 worker) / t(2 workers).
Medians of REPS runs; the ratios are formed within one repetition (the machine is shared).

``run()`` returns ``[{"name", "value", "unit", "target", "meets"}, ...]``.
Targets (issue 12): >= 2,500 sims/s; <= 10 s for the study; <= 15 % overhead; >= 1.7.
"""
from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
REPS = 3
SPEC = f"""
base: {REPO / 'config' / 'paper_circle.yaml'}
combos:
  - {{strategy: interception, controller: fosmc}}
  - {{strategy: reference, controller: fosmc}}
samples: 5000
seed: 1
vary:
  perturbation.v_amp: {{uniform: [0.0, 6.0]}}
  plant.mass_scale: {{uniform: [0.8, 1.25]}}
set: {{scenario.duration: 10.0, scenario.dt_control: 0.001, scenario.dt_plant: 0.001}}
chunk: 250
"""


def entry(name, value, unit, target=None, lower_is_better=False):
    """One figure; ``meets`` None without a target."""
    meets = None if target is None else bool(value <= target if lower_is_better else value >= target)
    return {'name': name, 'value': float(value), 'unit': unit,
            'target': (f'<= {target:g}' if lower_is_better else target) if target is not None else None,
            'meets': meets}


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _local(spec, todo):
    from diffbot_interception.studies.run import run_local
    return _timed(lambda: run_local(spec, todo, lambda i, r: None))


def _dask(spec, todo, client):
    from diffbot_interception.studies.run import run_dask
    return _timed(lambda: run_dask(spec, todo, lambda i, r: None, client))


def _cli(spec_path: Path) -> float:
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, '-m', 'diffbot_interception.tools.cli', 'study', str(spec_path),
                        '--out', str(Path(out) / 's'), '--no-figures'], check=True,
                       capture_output=True, timeout=900)
        return time.perf_counter() - t0


def _cluster(n):
    from distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host='127.0.0.1',
                           dashboard_address=None)
    return cluster, Client(cluster)


def run() -> list:
    from diffbot_interception.studies.design import load_spec
    from diffbot_interception.studies.run import chunks, run_chunk
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'bench.yaml'
        path.write_text(SPEC)
        spec = load_spec(path)
        todo = chunks(spec)
        run_chunk(spec, 0, 2)  # compile or load the cache, start numba's threads
        n = spec.n_rows
        local = [_local(spec, todo) for _ in range(REPS)]
        cli = [_cli(path) for _ in range(REPS)]
        c2, client2 = _cluster(2)
        c1, client1 = _cluster(1)
        try:
            for client in (client1, client2):  # warm: every worker loads the compiled kernels
                client.run(run_chunk, spec, 0, 2, 1)
            two, one, over, speedup = [], [], [], []
            for _ in range(REPS):
                t_local, t2, t1 = _local(spec, todo), _dask(spec, todo, client2), _dask(spec, todo, client1)
                two.append(t2)
                one.append(t1)
                over.append(t2 / t_local - 1.0)
                speedup.append(t1 / t2)
        finally:
            for client, cluster in ((client2, c2), (client1, c1)):
                client.close()
                cluster.close()
    med = statistics.median
    return [
        entry('study.load_average_1min', os.getloadavg()[0], 'runnable processes (2 cores; '
              'other users share them)'),
        entry('study.local_sims_per_s', n / med(local), 'simulations/s (10 s at 1 ms)', 2500),
        entry('study.local_robot_steps_per_s', n * 10_000 / med(local), 'robot-steps/s'),
        entry('study.study_10k_wall', med(cli), 's (diffbot study, 10,000 sims, fresh process)',
              10.0, lower_is_better=True),
        entry('study.dask2_sims_per_s', n / med(two), 'simulations/s (LocalCluster, 2 workers)'),
        entry('study.dask1_sims_per_s', n / med(one), 'simulations/s (LocalCluster, 1 worker)'),
        entry('study.dask2_overhead_vs_local', 100 * med(over), '% (2 workers vs local)', 15.0,
              lower_is_better=True),
        entry('study.dask_speedup_1_to_2_workers', med(speedup), 'x', 1.7),
    ]


if __name__ == '__main__':
    from run_all import format_table  # the one table of every benchmark
    print(format_table(run()))

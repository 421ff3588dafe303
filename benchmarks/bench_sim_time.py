"""Outside-simulator benchmark (issue 21 item 6): path error at 1x, 2x and 0.5x real time.

The stand-in simulator of diffbot_interception.testing.clock_sim (its own unicycle with a
0.1 s velocity lag, /clock and /odom at 100 / 50 Hz of sim time) drives reference, error
transform and controller (processes, use_sim_time:=true, config/real_robot.yaml) for 8 s of
sim time per run; ``ROUNDS`` runs per rate, interleaved.  Criterion: the median path error
at 2x and at 0.5x within 10 % + 5 mm of the 1x median.  Prints every run, the medians, the
load average and whether the criterion holds.

    .venv/bin/python benchmarks/bench_sim_time.py [--rounds 3]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diffbot_interception.testing.clock_sim import run_graph  # noqa: E402
from diffbot_interception.testing.domains import next_domain  # noqa: E402
from diffbot_interception.testing.graph import GraphProcess  # noqa: E402

RATES = (1.0, 2.0, 0.5)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--rounds', type=int, default=3, help='runs per rate (default: %(default)s)')
    args = p.parse_args(argv)
    os.chdir(Path(__file__).resolve().parents[1])
    errors = {r: [] for r in RATES}
    with tempfile.TemporaryDirectory(prefix='bench_sim_time_') as tmp:
        tmp = Path(tmp)
        started = []

        def spawn(name, cmd, domain):
            proc = GraphProcess(cmd, domain, log=tmp / f'{name}.log', cwd=tmp)
            started.append(proc)
            return proc

        for i in range(args.rounds):
            for rate in RATES:
                run = run_graph(spawn, tmp, next_domain(), rate, tag=f'_{i}_{rate:g}')
                errors[rate].append(run['path_error'])
                print(f'round {i} rate {rate:g}: path error {run["path_error"] * 1e3:.2f} mm, '
                      f'achieved {run["achieved"]:.3f} x, {run["commands"]:.1f} commands/s '
                      f'(load {os.getloadavg()[0]:.2f})', flush=True)
            for proc in started:
                proc.stop(timeout=10)
            started.clear()
    med = {r: statistics.median(e) for r, e in errors.items()}
    ok = True
    for rate in (2.0, 0.5):
        bound = 0.1 * med[1.0] + 0.005
        meets = abs(med[rate] - med[1.0]) <= bound
        ok &= meets
        print(f'rate {rate:g}: median {med[rate] * 1e3:.2f} mm vs 1x {med[1.0] * 1e3:.2f} mm '
              f'(allowed +- {bound * 1e3:.2f} mm): {"meets" if meets else "FAILS"}')
    print(f'load average {os.getloadavg()}, {os.cpu_count()} cores')
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())

"""Time ``make run`` (``bringup --config config/paper_circle.yaml``): wall and its parts.

Each run is timed from outside (process start to exit; and the CPU time of bringup and
every process it waited for, less dependent on the load than the wall) and split with
bringup's own last line (graph, report) and the composed process's log (its start-up up
to the first progress line, the scenario's steps, its end): the figures ``make run``'s
README paragraph states.  The load average is printed beside each run, as the machine is
shared.  Not a ``bench_*`` module: ``make bench`` does not run it (issue 25).

Usage: ``python benchmarks/make_run_timing.py [--runs 3] [--out DIR] [-- BRINGUP ARGS]``;
with ``PYTHONPATH=<tree>`` it times that tree's code.
"""
from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config' / 'paper_circle.yaml'
WALL = re.compile(r'bringup: wall ([\d.]+) s: graph ([\d.]+) s .* report ([\d.]+) s')
STAMP = re.compile(r'^\[\w+\] \[(\d+\.\d+)\] \[(\w+)\]: (.*)')


def _bringup() -> list:
    exe = Path(sys.executable).with_name('bringup')
    return [str(exe)] if exe.exists() else [sys.executable, '-m', 'diffbot_interception.launch.bringup']


def _log_times(log: Path, t0: float) -> dict:
    """Seconds after ``t0`` of: the first node built, the plant's t = 1 s and its last
    progress line, from the composed log's ROS time stamps (wall clock)."""
    out = {}
    for line in log.read_text(errors='replace').splitlines():
        m = STAMP.match(line)
        if not m:
            continue
        t, node, text = float(m.group(1)) - t0, m.group(2), m.group(3)
        if 'parameters read' in text:
            out.setdefault('first_node', t)
            out['nodes_built'] = t
        if node == 'plant' and text.startswith('progress: t = 1.0 '):
            out['t1'] = t
        if node == 'plant' and text.startswith('progress:'):
            out['last_step'] = t
    return out


def one_run(root: Path, i: int, extra) -> dict:
    run_dir = root / f'run{i}'
    load = os.getloadavg()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.time()
    proc = subprocess.run(_bringup() + ['--config', str(CONFIG), '--out', str(run_dir), *extra],
                          capture_output=True, text=True, cwd=root)
    wall = time.time() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)  # bringup and every process it waited for
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    if proc.returncode != 0:
        raise RuntimeError(f'bringup exited {proc.returncode}:\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}')
    m = WALL.search(proc.stdout)
    r = dict(wall=wall, cpu=cpu, load=load, load_after=os.getloadavg(), graph=float(m.group(2)),
             report=float(m.group(3)), bringup_wall=float(m.group(1)))
    r.update(_log_times(run_dir / 'logs' / 'composed.log', t0))
    return r


def say(i: int, r: dict) -> None:
    steps = r.get('last_step', float('nan')) - r.get('t1', float('nan'))
    print(f'run {i}: wall {r["wall"]:.2f} s, CPU {r["cpu"]:.2f} s of every process (bringup: '
          f'graph {r["graph"]:.2f}, report {r["report"]:.2f}; '
          f'{r["wall"] - r["bringup_wall"]:.2f} before and after its own clock: interpreter start, '
          f'imports, exit); nodes built at '
          f'{r.get("nodes_built", float("nan")):.2f} s, t = 1 s at {r.get("t1", float("nan")):.2f} s, '
          f'9,000 steps in {steps:.2f} s ({9000 / steps:.0f} steps/s); load average '
          f'{"/".join(f"{x:.2f}" for x in r["load"])} before, '
          f'{"/".join(f"{x:.2f}" for x in r["load_after"])} after', flush=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--runs', type=int, default=3, help='runs (default 3)')
    p.add_argument('--out', type=Path, help='keep the run directories here (default: temporary)')
    p.add_argument('bringup', nargs='*', help='more bringup arguments (after --)')
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix='make_run_timing_') as tmp:
        root = a.out or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        runs = []
        for i in range(a.runs):
            runs.append(one_run(root, i, a.bringup))
            say(i, runs[-1])
    walls = [r['wall'] for r in runs]
    print(f'wall: median {statistics.median(walls):.2f} s of {len(walls)} '
          f'(range {min(walls):.2f}-{max(walls):.2f}); CPU median '
          f'{statistics.median(r["cpu"] for r in runs):.2f} s; graph median '
          f'{statistics.median(r["graph"] for r in runs):.2f} s, report median '
          f'{statistics.median(r["report"] for r in runs):.2f} s; {os.cpu_count()} cores')
    return 0


if __name__ == '__main__':
    sys.exit(main())

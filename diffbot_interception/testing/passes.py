"""``make test``: the suite's two passes at the same time, the timing-sensitive one first in line.

The serial pass (``-m serial``: the graph files of test/conftest.py's ``SERIAL``, whose
assertions time a real graph) runs one test after another at normal CPU priority; the rest
(``-m "not serial"``, on ``--jobs`` xdist workers) runs beside it at a lower priority
(``nice`` ``NICE``, inherited by every graph it starts), so it takes the CPU time the serial
pass leaves: the realtime graphs of the serial pass mostly wait on their clocks.  Run one
after the other the passes took 7:35 + 14:03 (clean clone, 2026-12-22); at the same time at
one priority the serial files' periods and latencies failed under the second worker's load,
which is why they are a pass of their own.

The numba kernels are compiled once before either pass starts (testing/warm.py), so neither
pass compiles them while the other is timing a graph.  The parallel pass prints to the
terminal as it goes; the serial pass writes ``serial.log`` (path printed at the start) and
is printed whole when it ends.  Each pass's wall time is printed with the load average
beside it; the exit status is non-zero if either pass failed.

Usage: ``python -m diffbot_interception.testing.passes [--jobs N] [--nice N] [--passes
together|one-after-another] [-- pytest args]`` (the pytest arguments go to both passes, e.g.
``-x``).  ``one-after-another`` is the suite as it ran before (the parallel pass, then the
serial one alone); ``make test`` takes it from ``PASSES`` (see the Makefile for which is the
default and why).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from diffbot_interception.testing.warm import warm

NICE = 10  # the parallel pass's niceness: about a tenth of a core against a serial task
DURATIONS = '--durations=15'


def _load() -> str:
    return ', '.join(f'{x:.2f}' for x in os.getloadavg())


def _lower(nice: int):
    return lambda: os.nice(nice)


def commands(jobs: int, extra: list) -> dict:
    """``{pass: pytest argv}``: the serial pass and the parallel one."""
    pytest = [sys.executable, '-m', 'pytest', '-q', DURATIONS, *extra]
    return {'serial': [*pytest, '-m', 'serial', 'test'],
            'parallel': [*pytest, '-n', str(jobs), '--dist', 'loadgroup', '-m', 'not serial',
                         'test']}


def _wait(procs: dict, t0: float) -> tuple:
    """``({pass: wall seconds}, {pass: exit status})`` once every process ended."""
    ended, codes = {}, {}
    while len(codes) < len(procs):
        for name, proc in procs.items():
            if name not in codes and proc.poll() is not None:
                codes[name], ended[name] = proc.returncode, time.monotonic() - t0
                print(f'\n== {name} pass ended: exit {codes[name]}, {ended[name]:.0f} s '
                      f'wall (load average {_load()})', flush=True)
        time.sleep(0.5)
    return ended, codes


def one_after_another(cmds: dict) -> int:
    """The parallel pass, then the serial one (each at normal priority); the exit status."""
    codes, t0 = {}, time.monotonic()
    for name in ('parallel', 'serial'):
        start = time.monotonic()
        codes[name] = subprocess.call(cmds[name])
        print(f'== {name} pass: exit {codes[name]} in {(time.monotonic() - start) / 60:.1f} min '
              f'(load average {_load()})', flush=True)
    print(f'both passes: {(time.monotonic() - t0) / 60:.1f} min wall (load average {_load()})')
    return 0 if all(c == 0 for c in codes.values()) else 1


def run(jobs: int = 2, nice: int = NICE, extra=(), log_dir: Path | None = None,
        together: bool = True) -> int:
    """Both passes at once (module docstring), or ``together=False`` one after the other;
    the exit status (0: both passed)."""
    took = warm()
    print(f'numba kernels ready in {took:.1f} s (load average {_load()})', flush=True)
    if not together:
        return one_after_another(commands(jobs, list(extra)))
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix='diffbot-test-'))
    cmds, t0 = commands(jobs, list(extra)), time.monotonic()
    serial_log = log_dir / 'serial.log'
    print(f'serial pass -> {serial_log}; parallel pass (nice {nice}) below', flush=True)
    with open(serial_log, 'w') as out:
        serial = subprocess.Popen(cmds['serial'], stdout=out, stderr=subprocess.STDOUT)
        parallel = subprocess.Popen(cmds['parallel'], preexec_fn=_lower(nice))
        try:
            ended, codes = _wait({'serial': serial, 'parallel': parallel}, t0)
        except KeyboardInterrupt:  # Ctrl-C reached both passes too (one process group)
            for proc in (serial, parallel):
                proc.wait()
            print(serial_log.read_text(), flush=True)
            return 130
    print('\n== serial pass output', flush=True)
    print(serial_log.read_text(), flush=True)
    for name in ('parallel', 'serial'):
        print(f'{name} pass: exit {codes[name]} in {ended[name] / 60:.1f} min')
    print(f'both passes: {(time.monotonic() - t0) / 60:.1f} min wall (load average {_load()})')
    return 0 if all(c == 0 for c in codes.values()) else 1


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    extra = argv[argv.index('--') + 1:] if '--' in argv else []
    argv = argv[:argv.index('--')] if '--' in argv else argv
    p = argparse.ArgumentParser(prog='python -m diffbot_interception.testing.passes',
                                description=__doc__.split('\n\n')[0])
    p.add_argument('--jobs', type=int, default=2, help='xdist workers of the parallel pass')
    p.add_argument('--nice', type=int, default=NICE, choices=range(0, 20), metavar='0..19',
                   help=f'niceness of the parallel pass (default {NICE})')
    p.add_argument('--log-dir', type=Path, default=None, help='where serial.log goes')
    p.add_argument('--passes', choices=('together', 'one-after-another'), default='together',
                   help='both passes at once (the default), or the parallel pass and then the '
                        'serial one alone, at normal priority')
    args = p.parse_args(argv)
    return run(args.jobs, args.nice, extra, args.log_dir, args.passes == 'together')


if __name__ == '__main__':
    sys.exit(main())

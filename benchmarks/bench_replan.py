"""Replanning at a navigator's pace (issue 21 item 7): command gaps at the driver under replans.

Each layout (``--processes``, ``--composed``, ``--chain``: composed, the recorder apart) is a
real ``bringup --no-plant --standing``
(50 Hz control, Kanayama, the recorder on) beside two outside processes: the driver of
bench_robot_loop (``robot_loop_driver.py``: its own lagged unicycle, /odom at 50 Hz stamped
with its publish time, /cmd_vel receipts timed on its clock) and the stand-in navigator
(``replan_navigator.py``): one goal followed 10 s without replans (what the loaded machine
does on its own), then a new 2,000-pose FollowPath goal every second for ``--replans``
seconds (each preempting the last, from the robot's pose), then one 100,000-pose goal,
followed for 25 s.  Figures, from the driver's receipts:

- interval: time between consecutive commands the driver receives, max and p99 [ms], in
  the steady window, the replanning window (first replan + 1 s to the big goal) and the
  big goal's window (its send to 2 s after the reference follows it, at least 12 s),
  against the control period (20 ms); criterion: max <= 2 periods (no
  command delayed by more than one period);
- latency: from an /odom's publish to the first command the driver receives after it
  (the controller answers each odometry message);
- the big goal: how long the navigator took to serialize it, and from its send to the
  reference node's ``following a path`` log line (when the new plan took over).

Prints the load average before and after each run.  ``run()`` (``make bench``) returns the
max intervals of the processes and chain layouts.

    .venv/bin/python benchmarks/bench_replan.py [--layouts processes composed] [--replans 30]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diffbot_interception.testing.graph import GraphProcess, claim, start_bringup  # noqa: E402

HERE = Path(__file__).resolve().parent
DOMAIN = claim()[0]
RATE = 50.0
PERIOD_MS = 1e3 / RATE
BIG_WINDOW_NS = 12_000_000_000
STANDING = ('--no-plant', '--standing', '--startup-delay', '1', '--controller', 'kanayama',
            '--strategy', 'reference', '--set', 'scenario.trajectory=path', 'scenario.v_d=0.3',
            'scenario.dt_control=0.02', 'limits.v_max=0.8', 'limits.w_max=2.5')
LAYOUTS = {'processes': '--processes', 'composed': '--composed', 'chain': '--chain'}
LOG_LINE = re.compile(r'\[(\d+)\.(\d+)\] \[reference\]: following a path')


def load() -> str:
    return '/'.join(f'{x:.2f}' for x in os.getloadavg())


def window(receipts: np.ndarray, odom: np.ndarray, lo: int, hi: int) -> dict:
    """Command intervals and odom -> command delays [ms] in [lo, hi) [ns].

    An interval counts if it starts in the window (the silence after its last command
    included, up to the next command or the driver's last odometry); the delay of an odometry
    message published in the window is the time to the first command received after it.
    """
    ends = np.append(receipts, odom[-1])
    start = np.flatnonzero((receipts >= lo) & (receipts < hi))
    if start.size < 3:
        return {'commands': int(start.size)}
    gaps = (ends[start + 1] - ends[start]) * 1e-6
    o = odom[(odom >= lo) & (odom < hi)]
    k = np.searchsorted(receipts, o, side='right')
    delay = (ends[k] - o) * 1e-6
    return {'commands': int(start.size), 'interval_max': float(gaps.max()),
            'interval_p99': float(np.percentile(gaps, 99)), 'interval_p50': float(np.median(gaps)),
            'late': int((gaps > 2 * PERIOD_MS).sum()), 'latency_p99': float(np.percentile(delay, 99)),
            'latency_max': float(delay.max())}


def follow_times(log: Path) -> list[int]:
    """System times [ns] of the reference node's 'following a path' lines."""
    text = log.read_text(errors='replace') if log.exists() else ''
    return [int(a) * 1_000_000_000 + int(b.ljust(9, '0')[:9]) for a, b in LOG_LINE.findall(text)]


def one_run(root: Path, layout: str, replans: int, big: int, extra=()) -> dict:
    run_dir, env = root / layout, dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN))
    drv_out, nav_out = root / f'{layout}.driver.json', root / f'{layout}.nav.json'
    driver = GraphProcess([sys.executable, str(HERE / 'robot_loop_driver.py'), '--out', str(drv_out),
                           '--rate', str(RATE), '--seconds', str(replans + 180)], DOMAIN,
                          log=root / f'{layout}.driver.txt', env=env)
    bringup = start_bringup(run_dir, LAYOUTS[layout], *extra, *STANDING, domain=DOMAIN,
                            log=root / f'{layout}.bringup.txt')
    try:
        nav = GraphProcess([sys.executable, str(HERE / 'replan_navigator.py'), '--out', str(nav_out),
                            '--replans', str(replans), '--big-poses', str(big)], DOMAIN,
                           log=root / f'{layout}.nav.txt', env=env)
        nav.wait(timeout=replans + 300)
        if nav.returncode != 0:
            raise RuntimeError(f'navigator exited {nav.returncode}: '
                               + (root / f'{layout}.nav.txt').read_text()[-2000:])
    finally:
        for proc in (bringup, driver):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in (bringup, driver):
            try:
                proc.wait(timeout=60)
            except Exception:  # noqa: BLE001 - whatever it is, stop it
                proc.stop(timeout=10)
    timings, goals = json.loads(drv_out.read_text()), json.loads(nav_out.read_text())
    odom = np.array(sorted(timings['odom']), dtype=np.int64)
    receipts = np.array(sorted(r for _, r in timings['cmd']), dtype=np.int64)
    steady, first, last = goals[0], goals[1]['sent_ns'], goals[-1]
    log = run_dir / 'logs' / ('reference.log' if layout == 'processes' else 'composed.log')
    taken = [t for t in follow_times(log) if t >= last['sent_ns']]
    big_end = max(last['sent_ns'] + BIG_WINDOW_NS, taken[0] + 2_000_000_000 if taken else 0)
    return {'steady': window(receipts, odom, steady['sent_ns'] + 2_000_000_000, first),
            'replans': window(receipts, odom, first + 1_000_000_000, last['sent_ns']),
            'big': window(receipts, odom, last['sent_ns'], big_end),
            'big_serialize_s': (last['written_ns'] - last['sent_ns']) * 1e-9,
            'big_accepted_s': (last['accepted_ns'] - last['sent_ns']) * 1e-9 if 'accepted_ns' in last else None,
            'big_taken_s': (taken[0] - last['sent_ns']) * 1e-9 if taken else None}


def say_window(name: str, w: dict) -> str:
    if 'interval_max' not in w:
        return f'{name}: {w["commands"]} commands (too few)'
    meets = 'meets' if w['interval_max'] <= 2 * PERIOD_MS else 'FAILS'
    return (f'{name}: {w["commands"]} commands, interval p50/p99/max {w["interval_p50"]:.1f}/'
            f'{w["interval_p99"]:.1f}/{w["interval_max"]:.1f} ms (period {PERIOD_MS:g} ms; '
            f'{w["late"]} over 2 periods: {meets}), latency p99/max {w["latency_p99"]:.1f}/'
            f'{w["latency_max"]:.1f} ms')


def entries(layout: str, r: dict) -> list[dict]:
    """run_all's figures of one layout: max command interval per window [ms]."""
    out = []
    for key in ('steady', 'replans', 'big'):
        value = r[key].get('interval_max')
        target = None if key == 'steady' else 2 * PERIOD_MS
        out.append({'name': f'replan.{layout}.{key}.interval_max', 'value': value, 'unit': 'ms',
                    'target': target,
                    'meets': None if target is None or value is None else value <= target})
    return out


def run(layouts=('processes', 'chain'), replans: int = 30, say=print) -> list[dict]:
    """``make bench``: the layouts a standing session is run in, their figures."""
    out = []
    with tempfile.TemporaryDirectory(prefix='bench_replan_') as tmp:
        for layout in layouts:
            r = one_run(Path(tmp), layout, replans, 100000)
            say(f'{layout}: ' + say_window('replans', r['replans']) + f' (load {load()})')
            out += entries(layout, r)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--layouts', nargs='+', default=list(LAYOUTS), choices=list(LAYOUTS))
    p.add_argument('--replans', type=int, default=30, help='2,000-pose goals, one a second')
    p.add_argument('--big-poses', type=int, default=100000, help='poses of the last goal')
    p.add_argument('--bringup', nargs='*', default=[], metavar='ARG',
                   help='more bringup arguments, e.g. --no-record')
    p.add_argument('--keep', type=Path, help='keep the runs here (default: a temporary directory)')
    args = p.parse_args(argv)
    ok = True
    with tempfile.TemporaryDirectory(prefix='bench_replan_') as tmp:
        root = args.keep or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        for layout in args.layouts:
            before = load()
            t0 = time.monotonic()
            r = one_run(root, layout, args.replans, args.big_poses, args.bringup)
            print(f'{layout} (load {before} -> {load()}, {time.monotonic() - t0:.0f} s):', flush=True)
            print('  ' + say_window('one goal, no replans (the machine)', r['steady']))
            print('  ' + say_window('a 2,000-pose goal every second', r['replans']))
            print('  ' + say_window(f'{args.big_poses}-pose goal, its send to 2 s after it is '
                                    'followed (at least 12 s)', r['big']))
            taken, accepted = r['big_taken_s'], r['big_accepted_s']
            print(f'  {args.big_poses}-pose goal: the navigator serialized it in '
                  f'{r["big_serialize_s"]:.2f} s; follow_path accepted it '
                  f'{"never" if accepted is None else f"{accepted:.2f} s"} and the reference '
                  f'followed it {"never" if taken is None else f"{taken:.2f} s"} after its send',
                  flush=True)
            ok &= all(w.get('interval_max', 1e9) <= 2 * PERIOD_MS for w in (r['replans'], r['big']))
    print(f'load average {load()}, {os.cpu_count()} cores')
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())

"""Lockstep soak: one long bringup run with the recorder; memory per process, messages per topic.

Runs ``bringup`` (lockstep, paper scenario, recorder on) for ``--minutes`` simulated
minutes in ROS_DOMAIN_ID ``--domain-id`` with localhost discovery.  Every ``--period``
wall seconds it prints the resident memory (RSS, psutil) of every node process (bringup's
children).  At the end it prints, and checks:

- per process: RSS at start (the first sample once the plant has reported ``--warmup``
  simulated seconds, so imports, compiled kernels and DDS history queues are in), at the
  end (the last sample while the plant still ran) and the growth, against the bound
  ``--max-growth-mb`` (default 20 MB per process);
- per topic: messages published (the nodes' ``published: topic=count`` shutdown log lines
  in <run>/logs/*.log) versus recorded in the bag (``topic_counts``), any difference
  flagged; for a stamped topic also whether the missing ones lie before the first
  recorded message (start-up: published before the recorder had subscribed) or after;
  and the gaps the recorder itself counted in the publication sequence numbers;
- bringup exited 0 and no process outlived it.

It also prints the run's metrics line (J, from bringup's metrics.json).  Exit code 0 only
if every check holds, 1 otherwise (2: bad arguments).
"""
from __future__ import annotations

import argparse
import json
import math
import re
import signal
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from diffbot_interception.testing.graph import claim, running, start_bringup, watch

REPO = Path(__file__).resolve().parents[1]

DT_HELP = ('control period [s] (default 0.01: 10 simulated minutes are then 60,000 control steps, '
           'which the graph runs in a few wall minutes on two cores; at the 1 ms of the paper '
           'they would be 600,000 steps and take most of an hour. Every node does the same work '
           'and sends the same messages per control step whatever the period, so a leak per '
           'message or per step shows the same way; dt_plant stays 1 ms)')


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument('--minutes', type=float, default=10.0, help='simulated minutes')
    p.add_argument('--dt-control', type=float, default=0.01, help=DT_HELP)
    p.add_argument('--out', type=Path, default=None,
                   help='run directory (default: runs/<UTC time>_soak)')
    p.add_argument('--domain-id', type=int, default=None,
                   help='ROS_DOMAIN_ID of the run (default: one no other process holds)')
    p.add_argument('--period', type=float, default=5.0, help='RSS sample period [wall s]')
    p.add_argument('--warmup', type=float, default=10.0,
                   help='simulated seconds before the start RSS sample')
    p.add_argument('--max-growth-mb', type=float, default=20.0,
                   help='bound on each process\'s RSS growth from start to end [MB]')
    p.add_argument('--timeout', type=float, default=None,
                   help='wall-clock limit [s] (default: 60 s + 40 wall ms per control step)')
    args = p.parse_args(argv)
    if args.minutes <= 0 or args.dt_control <= 0 or args.period <= 0:
        p.error('--minutes, --dt-control and --period must be positive')
    if args.domain_id is None:
        args.domain_id = claim()[0]
    return args


def node_log(run_dir: Path, name: str) -> str:
    """The log holding node ``name``: its own (--processes) or the composed process's."""
    for path in (run_dir / 'logs' / f'{name}.log', run_dir / 'logs' / 'composed.log'):
        try:
            return path.read_text(errors='replace')
        except OSError:
            continue
    return ''


def sim_time(run_dir: Path) -> float:
    """The plant's latest ``progress: t = X`` [s] (0 before the first)."""
    text = node_log(run_dir, 'plant')
    found = re.findall(r'progress: t = ([0-9.]+)', text)
    return float(found[-1]) if found else 0.0


def published_counts(run_dir: Path) -> dict:
    """{topic: messages sent} from the nodes' ``published: a=1, b=2`` log lines."""
    out = {}
    for log in sorted((run_dir / 'logs').glob('*.log')):
        for line in log.read_text(errors='replace').splitlines():
            m = re.search(r'\]: published: (.*)$', line)
            if not m:
                continue
            for item in m.group(1).split(','):
                topic, sep, n = item.strip().partition('=')
                if sep:
                    out['/' + topic.lstrip('/')] = out.get('/' + topic.lstrip('/'), 0) + int(n)
    return out


def recorder_gaps(run_dir: Path) -> dict:
    """{topic: messages the recorder saw missing in the publication sequence numbers}."""
    text = node_log(run_dir, 'recorder')
    return {m.group(1): int(m.group(2)) for m in
            re.finditer(r'\]: (/\S+): \d+ received, (\d+) missed', text)}


def missing_after_start(bag, topic, dt_ns) -> tuple[int, float] | None:
    """(control steps missing after the first recorded one, t of the first) for a topic
    published once per control step with the step's stamp; None for other topics."""
    from diffbot_interception.wire.bag_messages import iter_decoded
    stamps = set()
    for item in iter_decoded(bag, [topic], log_time_order=False):
        msg = item.msg
        st = getattr(getattr(msg, 'header', None), 'stamp', None) or getattr(msg, 'clock', None)
        if st is None:
            return None
        stamps.add(st.sec * 1_000_000_000 + st.nanosec)
    if not stamps:
        return None
    first, last = min(stamps), max(stamps)
    expected = (last - first) // dt_ns + 1
    on_grid = {s for s in stamps if (s - first) % dt_ns == 0}
    return int(expected - len(on_grid)), first * 1e-9


def mb(n: int) -> float:
    return n / 2**20


class Sampler:
    """The ``tick`` of the watch loop: every ``period`` wall s, the RSS of each node process.

    ``samples``: ``(wall s, sim s, {node: rss})`` while the plant runs; ``names``: every
    node process seen, ``{pid: node}``.
    """

    def __init__(self, proc, run_dir: Path, period: float, t0: float):
        self.proc, self.run_dir, self.period, self.t0 = proc, run_dir, period, t0
        self.samples, self.names = [], {}
        self.next_sample = t0
        self.header_done = False
        self.plant_ended_at = None

    def __call__(self, pause: float) -> None:
        now = time.monotonic()
        if now >= self.next_sample:
            self.next_sample += self.period
            self.sample(now)
        time.sleep(pause)

    def sample(self, now: float) -> None:
        import psutil
        nodes = self.proc.nodes()
        self.names.update((p.pid, n) for n, p in nodes.items())
        rss = {}
        for name, p in nodes.items():
            try:
                rss[name] = p.memory_info().rss
            except psutil.Error:
                pass
        plant = 'plant' if 'plant' in nodes else 'composed'  # its process, as bringup runs it
        plant_alive = plant in nodes and running(nodes[plant])
        if rss and plant_alive:
            t_sim = sim_time(self.run_dir)
            self.samples.append((now - self.t0, t_sim, rss))
            self.print_row(now - self.t0, t_sim, rss)
        elif nodes and not plant_alive and self.plant_ended_at is None:
            self.plant_ended_at = now - self.t0

    def print_row(self, wall: float, t_sim: float, rss: dict) -> None:
        order = sorted(rss)
        if not self.header_done:
            print('  wall [s]  sim [s]  ' + '  '.join(f'{n:>15}' for n in order) + '   RSS [MB]',
                  flush=True)
            self.header_done = True
        print(f'  {wall:8.1f}  {t_sim:7.1f}  ' + '  '.join(f'{mb(rss[n]):15.1f}' for n in order),
              flush=True)


def run_soak(args, run_dir: Path, timeout: float):
    """bringup for the soak, watched to its end (or ``timeout``, or SIGINT/SIGTERM here).

    Returns (bringup's exit code, the Sampler, wall s, failures so far).
    """
    duration = args.minutes * 60.0
    interrupted = []
    old = {s: signal.signal(s, lambda *_: interrupted.append(True))
           for s in (signal.SIGINT, signal.SIGTERM)}
    t0 = time.monotonic()
    try:
        with start_bringup(run_dir, '--mode', 'lockstep', '--duration', repr(duration), '--set',
                           f'scenario.dt_control={args.dt_control}', 'scenario.dt_plant=0.001',
                           domain=args.domain_id, log=run_dir / 'bringup.txt', cwd=REPO) as proc:
            sampler = Sampler(proc, run_dir, args.period, t0)
            outcome = watch(proc, timeout, tick=sampler, period=0.05, stop=lambda: interrupted)
            proc.stop(timeout=30)  # bringup stops its nodes cleanly (SIGINT first)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    failures = []
    if outcome == 'stopped':
        failures.append('interrupted')
    if outcome == 'timeout':
        failures.append(f'bringup did not finish within {timeout:.0f} s (stopped)')
    if proc.returncode != 0:
        failures.append(f'bringup exited {proc.returncode}')
        print((run_dir / 'bringup.txt').read_text(errors='replace')[-3000:])
    if proc.outlived:
        failures.append(f'{len(proc.outlived)} process(es) outlived bringup: ' + ', '.join(
            f'{sampler.names.get(p.pid, "?")} pid {p.pid}' for p in proc.outlived))
    return proc.returncode, sampler, time.monotonic() - t0, failures


def check_memory(samples, args, failures) -> None:
    """Print RSS growth per process from the first sample after the warm-up to the last."""
    start = next((s for s in samples if s[1] >= args.warmup), None)
    end = samples[-1] if samples else None
    if start is None or end is None or start is end:
        failures.append('too few RSS samples after the warm-up to judge memory')
        return
    span = end[1] - start[1]
    print(f'\nRSS per process: start = first sample after {args.warmup:g} simulated s '
          f'(wall {start[0]:.0f} s, sim {start[1]:.0f} s), end = last sample while the plant '
          f'ran (wall {end[0]:.0f} s, sim {end[1]:.0f} s); bound: growth < '
          f'{args.max_growth_mb:g} MB per process')
    print(f'  {"process":16} {"start MB":>9} {"end MB":>9} {"growth MB":>10} {"growth %":>9} '
          f'{"MB/sim-min":>11}  check')
    for name in sorted(start[2]):
        a, b = start[2][name], end[2].get(name)
        if b is None:
            failures.append(f'{name}: no end sample')
            continue
        growth = mb(b - a)
        ok = growth < args.max_growth_mb
        rate = growth / (span / 60.0) if span > 0 else math.nan
        print(f'  {name:16} {mb(a):9.1f} {mb(b):9.1f} {growth:10.2f} {100 * (b - a) / a:8.1f}% '
              f'{rate:11.3f}  {"ok" if ok else "EXCEEDS BOUND"}')
        if not ok:
            failures.append(f'{name}: RSS grew {growth:.1f} MB (bound {args.max_growth_mb:g} MB)')


def _recorded(bag: Path, failures) -> dict:
    try:
        from diffbot_interception.bag.reader import topic_counts
        return topic_counts(bag)
    except Exception as exc:  # noqa: BLE001 - say why, fail the check
        failures.append(f'bag unreadable: {exc}')
        return {}


def _missing_note(bag: Path, topic: str, miss: int, dt_ns: int) -> str:
    """Where the missing messages of ``topic`` lie (before the first recorded, or later)."""
    where = missing_after_start(bag, topic, dt_ns) if topic != '/reference_path' else None
    if where is None:
        return ''
    after, first = where
    return (f' ({miss - after} before the first recorded message at t = {first:.2f} s, '
            f'i.e. published before the recorder subscribed; {after} later)')


def check_messages(run_dir: Path, dt_control: float, failures) -> None:
    """Print, per topic, published (the nodes' log lines) against recorded (the bag);
    returns the recorded counts."""
    bag = run_dir / 'bag'
    published, recorded = published_counts(run_dir), _recorded(bag, failures)
    gaps = recorder_gaps(run_dir)
    dt_ns = int(round(dt_control * 1e9))
    print('\nmessages per topic: published (nodes\' "published:" log lines) vs recorded (bag)')
    print(f'  {"topic":18} {"published":>10} {"recorded":>10} {"missing":>8} {"seq gaps":>9}  check')
    for topic in sorted(set(published) | set(recorded)):
        n_pub, n_rec, n_gap = published.get(topic), recorded.get(topic, 0), gaps.get(topic, 0)
        if n_pub is None:
            print(f'  {topic:18} {"?":>10} {n_rec:10d} {"":>8} {n_gap:9d}  (no publisher count)')
            continue
        miss = n_pub - n_rec
        note = 'ok' if miss == 0 and not n_gap else 'DROPPED'
        if miss != 0 and n_rec:
            note += _missing_note(bag, topic, miss, dt_ns)
        if miss != 0 or n_gap:
            failures.append(f'{topic}: {n_pub} published, {n_rec} recorded'
                            + (f', {n_gap} sequence gaps' if n_gap else ''))
        print(f'  {topic:18} {n_pub:10d} {n_rec:10d} {miss:8d} {n_gap:9d}  {note}')
    return recorded


def print_metrics(run_dir: Path, failures) -> None:
    """The run's metrics line (J, T_c, ...) from bringup's metrics.json."""
    try:
        runs = json.loads((run_dir / 'metrics.json').read_text())['runs']
    except (OSError, KeyError, ValueError) as exc:
        failures.append(f'no metrics.json: {exc}')
        return
    for r in runs:
        print(f'\nmetrics: {r["strategy"]} + {r["controller"]}, J_itse_own {r["J_itse_own"]}, '
              f'J_itse_pose {r["J_itse_pose"]}, T_c {r["T_c"]}, samples {r["samples"]}, '
              f'duration {r["duration"]} s, guard activations {r["guard_activations"]}, '
              f'non-finite commands {r["nonfinite_commands"]}')


def main(argv=None) -> int:
    args = parse_args(argv)
    steps = int(round(args.minutes * 60.0 / args.dt_control))
    stamp = datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    run_dir = args.out or REPO / 'runs' / f'{stamp}_soak'
    timeout = args.timeout or 60.0 + 0.04 * steps
    print(f'soak: {args.minutes:g} simulated minutes = {steps:,} control steps of '
          f'{args.dt_control * 1e3:g} ms (dt_plant 1 ms), lockstep with the recorder, '
          f'ROS_DOMAIN_ID={args.domain_id}; run directory {run_dir}', flush=True)
    run_dir.mkdir(parents=True, exist_ok=True)
    _, sampler, wall, failures = run_soak(args, run_dir, timeout)
    check_memory(sampler.samples, args, failures)
    recorded = check_messages(run_dir, args.dt_control, failures)
    ran = max(recorded.get('/odom', 1) - 1, 0)  # /odom at t = 0 and after every step
    print(f'\nwall time {wall:.1f} s for {ran:,} control steps run (of {steps:,} asked; '
          f'{ran / max(wall, 1e-9):.0f} steps/s including start-up and report)')
    print_metrics(run_dir, failures)
    print()
    if failures:
        print('soak: FAILED:\n  ' + '\n  '.join(failures))
        return 1
    print('soak: every check holds')
    return 0


if __name__ == '__main__':
    sys.exit(main())

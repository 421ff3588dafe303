"""Standing soak: bringup --standing for an hour under a stand-in navigator; codes, memory, leftovers.

Runs ``bringup --no-plant --standing`` (realtime, every node a process, the recorder on)
for ``--minutes`` wall minutes in a ROS domain of its own, the bag split every
``--bag-minutes`` (as a long session is recorded).  In this process: a stand-in
driver (testing.restart_driver: a unicycle with lags of its own) and a stand-in navigator
(testing.navigator, bt_navigator's part on ``follow_path``) that sends a FollowPath goal every
``--goal-period`` s (default 30): an arc from the robot's pose (radius 0.4-0.7 m, 200-300
degrees, left or right; seeded), which our follower completes in well under the period;
the first once the graph is linked to the driver both ways.
Of every ten goals, number 4 is cancelled ``--after`` s after it is sent (expected:
CANCELED, error_code NONE) and number 1 is preempted by a new arc from where the robot is
then (expected: the old one ABORTED, NONE, "preempted"; the new one SUCCEEDED, NONE); every
other goal is expected SUCCEEDED, NONE.  Every ``--period`` s it samples the resident memory
(RSS, psutil) of bringup and of each node process.  At the end it prints, and checks:

- every goal's final status and error code against the expected ones (each mismatch listed),
  and navigations.jsonl's results against the goals (a preempted goal and its successor are
  one navigation);
- per process: RSS at start (the first sample ``--warmup`` s after the session began, once
  imports, compiled kernels and the DDS queues are in), at the end, and the growth, against
  ``--max-growth-mb`` (20 MB); this process's own RSS is printed, not judged (a stand-in);
- bringup ends with 130 on SIGINT and no process of the graph is left.

Exit code 0 only if every check holds, 1 otherwise.  The load average is printed at the
start and the end (the machine may be shared).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import random
import signal
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import psutil

from diffbot_interception.testing.graph import claim, running, start_bringup

REPO = Path(__file__).resolve().parents[1]
STANDING = ('--no-plant', '--standing', '--startup-delay', '1', '--controller', 'kanayama',
            '--strategy', 'reference', '--set', 'scenario.trajectory=path',
            'scenario.dt_control=0.02', 'limits.v_max=0.8', 'limits.w_max=2.5',
            'limits.a_max=2.0', 'limits.alpha_max=8.0', 'limits.saturation=per_axis',
            # Nav2's default goal tolerance: with ours (0.1 m) a preempting goal whose replan
            # held the reference node 0.4 s (load 10 on two cores) ended 0.1 m short, Kanayama
            # unable to correct a lateral error at the held end (v_r = 0; issue 21 item 4),
            # and the progress checker failed it 10 s later
            'navigation.xy_goal_tolerance=0.25')
KINDS = {1: 'preempt', 4: 'cancel'}   # goal number % 10 -> what the navigator does to it
ODOM_READERS = 4   # reference, error_transform, follow_path, recorder


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument('--minutes', type=float, default=60.0, help='wall minutes of the session')
    p.add_argument('--goal-period', type=float, default=30.0, help='a goal every this many s')
    p.add_argument('--after', type=float, default=3.0,
                   help='s after sending that a goal is cancelled or preempted')
    p.add_argument('--period', type=float, default=10.0, help='RSS sample period [s]')
    p.add_argument('--warmup', type=float, default=60.0, help='s before the start RSS sample')
    p.add_argument('--max-growth-mb', type=float, default=20.0,
                   help="bound on each process's RSS growth from start to end [MB]")
    p.add_argument('--seed', type=int, default=1, help='seed of the arcs')
    p.add_argument('--bag-minutes', type=float, default=10.0,
                   help='recorder.max_bag_duration in minutes: the bag is split (README '
                        '"Standing controller": a new file starts a new chunk index)')
    p.add_argument('--out', type=Path, default=None,
                   help='run directory (default: runs/<UTC time>_soak_standing)')
    p.add_argument('--domain-id', type=int, default=None,
                   help='ROS_DOMAIN_ID (default: one no other process holds)')
    args = p.parse_args(argv)
    if min(args.minutes, args.goal_period, args.after, args.period) <= 0:
        p.error('--minutes, --goal-period, --after and --period must be positive')
    if args.after >= args.goal_period / 2:
        p.error(f'--after must be below half of --goal-period ({args.goal_period / 2:g} s)')
    if args.domain_id is None:
        args.domain_id = claim()[0]
    return args


def arc(pose, radius: float, sweep: float, side: int, n: int = 41):
    """``n`` points of a circular arc [m] from ``pose`` (x, y, theta), tangent to its heading,
    turning left (``side`` 1) or right (-1) through ``sweep`` [rad]."""
    x, y, th = pose
    cx, cy = x - side * radius * math.sin(th), y + side * radius * math.cos(th)
    phi0 = th - side * math.pi / 2
    return [(cx + radius * math.cos(phi0 + side * sweep * k / (n - 1)),
             cy + radius * math.sin(phi0 + side * sweep * k / (n - 1))) for k in range(n)]


def mb(n: int) -> float:
    return n / 2**20


class Soak:
    """The session: the stand-ins on a Listener node, the RSS samples, the goals' outcomes."""

    def __init__(self, args, proc, lis):
        from diffbot_interception.testing.navigator import Navigator
        from diffbot_interception.testing.restart_driver import RestartingDriver
        self.args, self.proc, self.lis = args, proc, lis
        self.driver = RestartingDriver(lis.node)
        self.nav = Navigator(lis, server_timeout=120.0)
        self.wait_connected()
        self.rng = random.Random(args.seed)
        self.t0 = time.monotonic()
        self.samples, self.names, self.next_sample = [], {}, self.t0
        self.goals, self.failures = [], []

    def wait_connected(self, timeout: float = 120.0) -> None:
        """Until the graph is linked to the driver both ways (a navigator starts once the
        controller server is up; on two shared cores discovery can take seconds)."""
        node = self.lis.node
        linked = lambda: (node.count_publishers('/cmd_vel') >= 1   # noqa: E731
                          and self.driver.pub.get_subscription_count() >= ODOM_READERS)
        if not self.lis.spin_for(timeout, linked):
            raise RuntimeError(f'the graph did not link to the driver within {timeout:g} s')
        self.lis.spin_for(2.0)

    def spin(self, seconds: float, until=None) -> bool:
        """Spin the stand-ins for up to ``seconds``, sampling RSS on the way."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if self.lis.spin_for(min(0.5, end - time.monotonic()), until):
                return True
            self.sample()
            if self.proc.poll() is not None:
                raise RuntimeError(f'bringup exited {self.proc.returncode} during the soak')
        return until is not None and bool(until())

    def sample(self) -> None:
        now = time.monotonic()
        if now < self.next_sample:
            return
        self.next_sample += self.args.period
        procs = dict(self.proc.nodes(), bringup=psutil.Process(self.proc.pid))
        self.names.update((p.pid, n) for n, p in procs.items())
        rss = {}
        for name, p in procs.items():
            try:
                rss[name] = p.memory_info().rss
            except psutil.Error:
                pass
        rss['(soak: stand-ins)'] = psutil.Process().memory_info().rss
        self.samples.append((now - self.t0, rss))
        self.driver.commands.clear()   # the stand-in keeps no history over the hour

    def new_goal(self):
        pose = (self.driver.s[0], self.driver.s[1], self.driver.s[2])
        path = arc(pose, self.rng.uniform(0.4, 0.7), math.radians(self.rng.uniform(200, 300)),
                   self.rng.choice((1, -1)))
        return self.nav.send(self.nav.goal(path))

    def wait(self, g, timeout: float) -> None:
        if not self.spin(timeout, g['result'].done):
            g.update(status=None, code=None, msg=f'no result within {timeout:.0f} s', ended=None)
            return
        self.nav.wait(g, 1.0)

    def judge(self, number: int, kind: str, g, expect: tuple, says: str = '') -> None:
        from action_msgs.msg import GoalStatus
        names = {GoalStatus.STATUS_SUCCEEDED: 'SUCCEEDED', GoalStatus.STATUS_CANCELED: 'CANCELED',
                 GoalStatus.STATUS_ABORTED: 'ABORTED'}
        got = (names.get(g['status'], str(g['status'])), g['code'])
        ok = got == expect and says in (g['msg'] or '')
        took = '' if g['ended'] is None else f'{g["ended"] - g["sent"]:.1f} s'
        line = (f'goal {number:3d} {kind:9} {got[0]:>9}/{got[1]}  {took:>7}  '
                f'{"ok" if ok else "EXPECTED " + "/".join(map(str, expect))}: {g["msg"]}')
        print(line, flush=True)
        self.goals.append((number, kind, ok))
        if not ok:
            self.failures.append(line)

    def slot(self, number: int) -> None:
        """Goal ``number``: sent now, cancelled or preempted as KINDS says, judged."""
        kind = KINDS.get(number % 10, 'plain')
        left = self.args.goal_period - 1.0
        g = self.new_goal()
        if kind == 'plain':
            self.wait(g, left)
            return self.judge(number, kind, g, ('SUCCEEDED', 0))
        self.spin(self.args.after, g['result'].done)
        if kind == 'cancel':
            self.nav.cancel(g)
            self.wait(g, left - self.args.after)
            return self.judge(number, kind, g, ('CANCELED', 0))
        new = self.new_goal()
        self.wait(g, 5.0)
        self.judge(number, 'preempted', g, ('ABORTED', 0), 'preempted')
        self.wait(new, left - self.args.after - 5.0)
        self.judge(number, 'preempter', new, ('SUCCEEDED', 0))

    def run(self, stop) -> None:
        count = int(self.args.minutes * 60.0 // self.args.goal_period)
        for number in range(count):
            start = self.t0 + number * self.args.goal_period
            self.spin(max(start - time.monotonic(), 0.0))
            if stop():
                self.failures.append('interrupted')
                return
            self.slot(number)
        self.spin(max(self.t0 + count * self.args.goal_period - time.monotonic(), 0.0))
        self.next_sample = 0.0
        self.sample()   # the end sample, the session still running


def expected_navigations(goals) -> list:
    """navigations.jsonl's results as the goals expect them (preempted + preempter = one)."""
    out = []
    for _number, kind, _ok in goals:
        out += {'plain': ['succeeded'], 'cancel': ['canceled'], 'preempter': ['succeeded'],
                'preempted': []}[kind]
    return out


def check_memory(samples, args, failures) -> None:
    start = next((s for s in samples if s[0] >= args.warmup), None)
    end = samples[-1] if samples else None
    if start is None or start is end:
        failures.append('too few RSS samples after the warm-up to judge memory')
        return
    hours = (end[0] - start[0]) / 3600.0
    print(f'\nRSS per process: start = first sample after {args.warmup:g} s (at {start[0]:.0f} s), '
          f'end = last sample (at {end[0]:.0f} s); bound: growth < {args.max_growth_mb:g} MB')
    print(f'  {"process":20} {"start MB":>9} {"end MB":>9} {"growth MB":>10} {"MB/hour":>8}  check')
    for name in sorted(start[1]):
        a, b = start[1][name], end[1].get(name)
        if b is None:
            failures.append(f'{name}: no end sample')
            continue
        growth, judged = mb(b - a), not name.startswith('(')
        ok = growth < args.max_growth_mb
        note = ('ok' if ok else 'EXCEEDS BOUND') if judged else '(not judged)'
        print(f'  {name:20} {mb(a):9.1f} {mb(b):9.1f} {growth:10.2f} '
              f'{growth / hours if hours else math.nan:8.2f}  {note}')
        if judged and not ok:
            failures.append(f'{name}: RSS grew {growth:.1f} MB (bound {args.max_growth_mb:g} MB)')


def finish(proc, soak, run_dir: Path, failures) -> None:
    """SIGINT bringup; check its exit code, the leftovers and navigations.jsonl."""
    pids = [p for p in proc.track().values()]
    proc.stop(timeout=30)
    if proc.returncode != 130:
        failures.append(f'bringup exited {proc.returncode} on SIGINT (expected 130)')
    left = proc.outlived + [p for p in pids if running(p)]
    if left:
        failures.append('processes left: ' + ', '.join(
            f'{soak.names.get(p.pid, "?")} pid {p.pid}' for p in left))
    print(f'\nbringup exit {proc.returncode}; {len(pids)} graph process(es), '
          f'{len(left)} left after it', flush=True)
    log = run_dir / 'navigations.jsonl'
    got = [json.loads(x)['result'] for x in log.read_text().splitlines()] if log.exists() else []
    want = expected_navigations(soak.goals)
    print(f'navigations.jsonl: {len(got)} navigation(s), '
          + ', '.join(f'{r} {got.count(r)}' for r in sorted(set(got))))
    if got != want:
        failures.append(f'navigations.jsonl results {got} differ from the expected {want}')


def main(argv=None) -> int:
    from diffbot_interception.testing.listener import Listener
    args = parse_args(argv)
    stamp = datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    run_dir = args.out or REPO / 'runs' / f'{stamp}_soak_standing'
    run_dir.mkdir(parents=True, exist_ok=True)
    print(f'standing soak: {args.minutes:g} min, a goal every {args.goal_period:g} s, '
          f'bag split every {args.bag_minutes:g} min, ROS_DOMAIN_ID={args.domain_id}, '
          f'run directory {run_dir}; load average '
          + ' '.join(f'{x:.2f}' for x in os.getloadavg()), flush=True)
    interrupted = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: interrupted.append(True))
    lis = Listener(args.domain_id, 'stand_in_navigator')
    split = f'recorder.max_bag_duration={args.bag_minutes * 60.0:g}'
    proc = start_bringup(run_dir, *STANDING, split, domain=args.domain_id,
                         log=run_dir / 'bringup.txt', cwd=REPO)
    soak, failures = None, []
    try:
        soak = Soak(args, proc, lis)
        soak.run(lambda: interrupted)
        failures += soak.failures
    except RuntimeError as exc:
        failures.append(str(exc))
    finally:
        if soak is None:
            proc.stop(timeout=30)
        else:
            finish(proc, soak, run_dir, failures)
        lis.close()
    if soak is not None:
        bad = sum(1 for g in soak.goals if not g[2])
        print(f'goals: {len(soak.goals)} judged, {bad} not as expected')
        check_memory(soak.samples, args, failures)
    print('load average at the end ' + ' '.join(f'{x:.2f}' for x in os.getloadavg()))
    if failures:
        print('\nstanding soak: FAILED:\n  ' + '\n  '.join(failures))
        return 1
    print('\nstanding soak: every check holds')
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""The robot's loop at 100 Hz: odom -> cmd_vel latency and cmd_vel jitter at an outside driver.

Issue 25 item 3.  Each configuration is a real ``bringup --no-plant --config
config/real_robot.yaml --set scenario.dt_control=0.01`` (realtime, recorder on, FOSMC on
a 1 m circle anchored at the robot) beside an outside driver process
(``robot_loop_driver.py``: its own lag-and-integrator dynamics, /odom at 100 Hz stamped
with its own publish time, /cmd_vel received on an EventsExecutor).  Figures, from the
driver's own clock readings (one system clock for every process):

- latency: the driver's publish time of an /odom to its receipt (callback entry, before
  decoding) of the command that answers it.  Matched by stamp: the error transform stamps
  its /tracking_error with the /odom stamp, and the controller computes one command per
  tracking error and stamps it with its clock just before publishing, so the command
  stamped c answers the odom whose stamp the latest /tracking_error written before c
  carries (write times: the DDS source timestamps in the bag).
- jitter: |period - 10 ms| of the commands the driver receives (receipt times); beside it
  the driver's own /odom period jitter, which the commands inherit (the controller answers
  each odom).
- hops (where the time goes): odom publish -> /tracking_error write (DDS to the error
  transform + its callback), -> command stamp (DDS or in-process delivery to the
  controller + its callback), -> driver receipt (DDS to the driver + its dispatch).
- CPU per 10 ms period of each process (user + system, all threads, psutil) over scenario
  t = duration / 2 to duration - 0.5 s: load-independent, unlike the latencies.
- answered: the share of odometry messages a command answered; first_answer: the
  scenario time of the first one (start-up: the nodes load their numba kernels, the
  reference builds its trajectory at t = 0).

Samples: from 0.5 s after the first answered odometry message (at least scenario t =
0.3 s) to the scenario's end.  Configurations (``CONFIGS``: --processes, --chain,
--composed, --chain with ros.viz_rate 0), interleaved round by round, so a busy spell of
the shared machine hits them all; ratios are taken between configurations of one
invocation.  Also the composed simulated case (``bringup --composed --mode realtime`` with
our plant, paper scenario, 100 Hz control, 1 kHz plant), from its bag: our plant's /odom
write times to the recorder's receipt of /cmd_vel.  The 1-minute load average is printed
before and after each run.  Target (issue 25): p99 < 1 ms of both on a quiet machine
(load average < 0.5 before the run).  ``--profile``: first one run of each configuration
under cProfile (:data:`SITE`), the callbacks' CPU per call printed.

``run()`` returns the figures; as a script: ``python benchmarks/bench_robot_loop.py
[--rounds N] [--duration S] [--configs ...] [--profile] [--out DIR]``.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from diffbot_interception.testing.graph import GraphProcess, claim, start_bringup, watch

sys.path.insert(0, str(Path(__file__).resolve().parent))  # run_all imports this by its path
from bench_graph import _percentiles as percentiles  # noqa: E402  (one definition of the figures)
from robot_loop_profile import profile_summary, profiled_env  # noqa: E402

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
ROBOT_YAML = REPO / 'config' / 'real_robot.yaml'
PAPER_YAML = REPO / 'config' / 'paper_circle.yaml'
DOMAIN = claim()[0]
RATE = 100.0  # [Hz] odometry and control
PERIOD_NS = int(round(1e9 / RATE))
TARGET_MS = 1.0  # p99 latency and jitter (issue 25)
DURATION = 6.0  # [s] scenario per run
STARTUP = 5.0  # [s] bringup --startup-delay
SKIP_NS = 300_000_000  # commands before scenario t = 0.3 s are start-up
SETTLE_NS = 500_000_000  # and so is the first 0.5 s after the first answered odometry
#: name -> bringup flags and --set items of the --no-plant configurations; chain_no_markers:
#: the chain without the error transform's /markers (ros.viz_rate 0), what they cost
CONFIGS = {'processes': (['--processes'], []), 'chain': (['--chain'], []),
           'composed': (['--composed'], []), 'chain_no_markers': (['--chain'], ['ros.viz_rate=0']),
           'processes_normal': (['--processes'], ['ros.rt_priority=0'])}
#: real_robot.yaml's ros.rt_priority: the chain under SCHED_FIFO 50 in every configuration
#: but processes_normal (normal scheduling, as before); the simulated case takes it too
RT_PRIORITY = 50
#: the outside driver's own SCHED_FIFO priority (--driver-rt-priority; 0: normal scheduling)
DRIVER = {'rt_priority': 0}


def load() -> float:
    return os.getloadavg()[0]




def ms(p) -> str:
    return '/'.join(f'{p[k] * 1e3:.2f}' for k in ('p50', 'p99', 'max'))


def bag_series(bag, topic):
    """(header stamps, write times, receive times) [ns] of ``topic`` in the bag, in write-time
    order (write: the DDS source timestamp; receive: when the recorder took it)."""
    from diffbot_interception.bag.reader import iter_raw
    from diffbot_interception.wire.bag_messages import deserialize
    rows = []
    for raw in iter_raw(bag, [topic]):
        s = deserialize(raw.type, raw.data).header.stamp
        rows.append((s.sec * 1_000_000_000 + s.nanosec, raw.publish_time_ns, raw.log_time_ns))
    a = np.array(sorted(rows, key=lambda r: r[1]), dtype=np.int64).reshape(-1, 3)
    return a[:, 0], a[:, 1], a[:, 2]


def answers(odom, cmd, bag: Path) -> np.ndarray:
    """Rows (receipt, odom publish, /tracking_error write, command stamp) [ns] of each command
    that answers an odometry message (matched by stamp, module docstring), in receipt order.

    ``odom``: {stamp: publish time} [ns]; ``cmd``: rows (header stamp, receipt) [ns] of the
    commands as their receiver took them.
    """
    e_stamp, e_write, _ = bag_series(bag, '/tracking_error')
    cmd = np.array(sorted(map(tuple, cmd), key=lambda r: r[1]), dtype=np.int64).reshape(-1, 2)
    idx = np.searchsorted(e_write, cmd[:, 0], side='right') - 1
    seen, rows = set(), []
    for (c, recv), i in zip(cmd.tolist(), idx.tolist()):
        o = odom.get(int(e_stamp[i])) if i >= 0 else None
        if o is None or i in seen:
            continue  # before any error, not this odometry's, or a second command of one
        seen.add(i)
        rows.append((recv, o, int(e_write[i]), c))
    return np.array(rows, dtype=np.int64).reshape(-1, 4)


def loop_timing(odom, cmd, bag: Path, t0_ns: int, hi_ns: int) -> dict:
    """Latency, jitter and hops of one run (module docstring); times [s].

    The loop is timed in steady state: from ``SETTLE_NS`` after the first answered
    odometry message (the reference node starts at scenario t = 0 ``t0_ns``, and builds
    its trajectory then) to ``hi_ns``; ``first_answer`` [s] is that first answer's
    scenario time.
    """
    rows = answers(odom, cmd, bag)
    if not len(rows):
        raise RuntimeError('no command answered an odometry message')
    first = int(rows[0, 0])
    lo_ns = max(t0_ns + SKIP_NS, first + SETTLE_NS)
    rows = rows[(rows[:, 0] >= lo_ns) & (rows[:, 0] <= hi_ns)]
    recv, o, e, c = (rows[:, k] for k in range(4))
    cmd = np.array(cmd, dtype=np.int64).reshape(-1, 2)
    got = np.sort(cmd[(cmd[:, 1] >= lo_ns) & (cmd[:, 1] <= hi_ns), 1])
    o_pub = np.sort(np.fromiter(odom.values(), dtype=np.int64))
    o_win = o_pub[(o_pub >= lo_ns - PERIOD_NS) & (o_pub <= hi_ns - PERIOD_NS)]
    return {
        'latency': percentiles((recv - o) * 1e-9), 'hop_error_transform': percentiles((e - o) * 1e-9),
        'hop_controller': percentiles((c - e) * 1e-9), 'hop_receiver': percentiles((recv - c) * 1e-9),
        'jitter': percentiles(np.abs(np.diff(got) - PERIOD_NS) * 1e-9),
        'odom_jitter': percentiles(np.abs(np.diff(o_win) - PERIOD_NS) * 1e-9),
        'commands': int(len(got)), 'matched': int(len(rows)), 'odoms': int(len(o_win)),
        'answered': int(np.sum((o >= lo_ns - PERIOD_NS) & (o <= hi_ns - PERIOD_NS))),
        'first_answer': (first - t0_ns) * 1e-9,
        'window': ((lo_ns - t0_ns) * 1e-9, (hi_ns - t0_ns) * 1e-9),
    }


def scenario_start_ns(run_dir: Path) -> int:
    from diffbot_interception.core.params import load_config
    return int(round(load_config(run_dir / 'params.yaml').ros.start_time * 1e9))


def run_bringup(run_dir: Path, args, timeout: float, env=None, window=None) -> None:
    """bringup to its end (``window``: a :class:`Window`); RuntimeError (with its
    log's end) unless it exits 0."""
    log = run_dir.parent / f'{run_dir.name}.bringup.txt'
    with start_bringup(run_dir, *args, domain=DOMAIN, log=log, cwd=REPO, env=env) as proc:
        if window is not None:
            window.bringup = proc
        if watch(proc, timeout, tick=window.tick if window else None) == 'timeout':
            raise TimeoutError(f'bringup {" ".join(args)} ran longer than {timeout} s')
    if proc.returncode != 0:
        raise RuntimeError(f'bringup {" ".join(args)} exited {proc.returncode}:\n'
                           f'{log.read_text(errors="replace")[-2000:]}')


WARM = '''
import sys
import rclpy
from diffbot_interception.core.params import dump_config, load_config
from diffbot_interception.core.reference import build_reference
from diffbot_interception.nodes.composed import build_nodes
cfg = load_config(sys.argv[1], {'ros.mode': 'realtime', 'scenario.dt_control': 0.01})
dump_config(cfg, sys.argv[2])
build_reference(cfg, anchor_pose=(0.0, 0.0, 0.0))  # what the reference compiles at its first /odom
rclpy.init(args=['warm', '--ros-args', '--params-file', sys.argv[2]])
for node in build_nodes(['reference', 'error_transform', 'controller', 'plant'], False, None).values():
    node.destroy_node()
rclpy.try_shutdown()
'''


def warm_kernels(root: Path) -> float:
    """Build every node once in a process of its own, so that the numba kernels they load
    are in the on-disk cache before a timed run (a fresh clone compiles them here, not in
    a run's first seconds); returns the seconds it took."""
    import subprocess
    t0 = time.monotonic()
    for config in (ROBOT_YAML, PAPER_YAML):
        subprocess.run([sys.executable, '-c', WARM, str(config), str(root / 'warm.yaml')],
                       check=True, cwd=REPO, capture_output=True, timeout=600,
                       env=dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN)))
    return time.monotonic() - t0


def robot_run(root: Path, name: str, flags, duration: float, env=None) -> dict:
    """One --no-plant run beside the outside driver; loop_timing() of it.  With an ``env``
    of :func:`profiled_env`, its processes are profiled over the :class:`Window`: scenario
    t = duration / 2 to duration - 0.5 s (the CPU times too)."""
    run_dir = root / name
    out = root / f'{name}.driver.json'
    cmd = [sys.executable, str(HERE / 'robot_loop_driver.py'), '--out', str(out),
           '--seconds', str(STARTUP + duration + 60.0), '--rt-priority', str(DRIVER['rt_priority'])]
    flags, sets = flags
    args = ['--no-plant', '--config', str(ROBOT_YAML), *flags, '--duration', str(duration),
            '--startup-delay', str(STARTUP), '--no-figures', '--set', 'scenario.dt_control=0.01',
            *sets]
    with GraphProcess(cmd, DOMAIN, log=root / f'{name}.driver.txt', env=env) as driver:
        window = Window(run_dir, driver, duration / 2, duration - 0.5, profile=env is not None)
        run_bringup(run_dir, args, STARTUP + duration + 120.0, env, window)
        driver.stop()
    if not out.exists():
        raise RuntimeError(f'the driver wrote no {out}: {(root / f"{name}.driver.txt").read_text()}')
    t0 = scenario_start_ns(run_dir)
    data = json.loads(out.read_text())
    timing = loop_timing({t: t for t in data['odom']}, data['cmd'], run_dir / 'bag',
                         t0, t0 + int(duration * 1e9))
    timing['cpu'] = window.cpu_per_period()
    return timing


def simulated_run(root: Path, name: str, duration: float) -> dict:
    """The composed simulated case: our plant's /odom write times and the recorder's
    receipt of /cmd_vel, from the bag (no outside process there to time it)."""
    run_dir = root / name
    run_bringup(run_dir, ['--composed', '--mode', 'realtime', '--config', str(PAPER_YAML),
                          '--duration', str(duration), '--startup-delay', str(STARTUP),
                          '--no-figures', '--set', 'scenario.dt_control=0.01',
                          'scenario.dt_plant=0.001', f'ros.odom_rate={RATE:g}',
                          f'ros.rt_priority={RT_PRIORITY}'],
                STARTUP + duration + 120.0)
    o_stamp, o_write, _ = bag_series(run_dir / 'bag', '/odom')
    odom = {}
    for stamp, write in zip(o_stamp.tolist(), o_write.tolist()):
        odom.setdefault(stamp, write)
    c_stamp, _, c_recv = bag_series(run_dir / 'bag', '/cmd_vel')
    cmd = np.stack([c_stamp, c_recv], axis=1)
    t0 = scenario_start_ns(run_dir)
    return loop_timing(odom, cmd, run_dir / 'bag', t0, t0 + int(duration * 1e9))


def say_run(say, name: str, t: dict, before: float, after: float) -> None:
    hops = ''.join(f', {k[4:]} {ms(t[k])}' for k in ('hop_error_transform', 'hop_controller',
                                                        'hop_receiver'))
    cpu = ', '.join(f'{n} {c * 1e6:.0f}' for n, c in sorted(t.get('cpu', {}).items()))
    say(f'  {name}: load {before:.2f} -> {after:.2f}; {t["answered"]} of {t["odoms"]} odometry '
        f'messages answered ({t["commands"]} commands) in scenario t = {t["window"][0]:.1f}-'
        f'{t["window"][1]:.1f} s, the first at {t["first_answer"]:.2f} s; p50/p99/max [ms] latency '
        f'{ms(t["latency"])}, jitter {ms(t["jitter"])}, '
        f'odom jitter {ms(t["odom_jitter"])}; hops{hops[1:]}'
        + (f'; CPU per 10 ms period [us]: {cpu}' if cpu else ''))


class Window:
    """``tick(period)`` for :func:`watch`: at scenario t = ``start`` and ``stop`` [s] reads
    the CPU time (user + system, all threads) of the graph's node processes, and, with
    ``profile``, sends them and the driver SIGUSR1, then SIGUSR2 (see :data:`SITE`)."""

    def __init__(self, run_dir: Path, driver, start: float, stop: float, profile=False):
        self.run_dir, self.driver, self.window = run_dir, driver, (start, stop)
        self.profile, self.bringup, self.sent = profile, None, 0
        self.cpu = [{}, {}]  # {process name: CPU s} at start, at stop

    def tick(self, period: float) -> None:
        time.sleep(period)
        if self.bringup is None or self.sent == 2 or not (self.run_dir / 'params.yaml').exists():
            return
        t = time.time() - scenario_start_ns(self.run_dir) * 1e-9
        if t < self.window[self.sent]:
            return
        nodes = self.bringup.nodes()
        for name, proc in nodes.items():
            try:
                c = proc.cpu_times()
                self.cpu[self.sent][name] = c.user + c.system
            except Exception:  # noqa: BLE001 - gone: no figure for it
                pass
        if self.profile:
            for proc in [*nodes.values(), self.driver]:
                proc.send_signal((signal.SIGUSR1, signal.SIGUSR2)[self.sent])
        self.sent += 1

    def cpu_per_period(self) -> dict:
        """{process: CPU [s] per control period} over the window."""
        periods = (self.window[1] - self.window[0]) * RATE
        return {n: (self.cpu[1][n] - c0) / periods for n, c0 in self.cpu[0].items()
                if n in self.cpu[1]}


# ----------------------------------------------------------------------------- the benchmark

def entry(name, value, unit, target=None, meets=None):
    return {'name': name, 'value': None if value is None else float(value), 'unit': unit,
            'target': target, 'meets': meets}


def measure(root: Path, rounds: int, duration: float, say, configs=CONFIGS) -> dict:
    """``{config: [timing per round]}``, configurations interleaved, the simulated one too."""
    runs = {name: [] for name in (*configs, 'simulated_composed')}
    for r in range(rounds):
        for name in runs:
            before = load()
            if name == 'simulated_composed':
                t = simulated_run(root, f'{name}_{r}', duration)
            else:
                t = robot_run(root, f'{name}_{r}', configs[name], duration)
            t['load'] = (before, load())
            say_run(say, f'{name}_{r}', t, *t['load'])
            runs[name].append(t)
    return runs


def median_of(runs, key, p) -> float:
    return float(np.median([t[key][p] for t in runs]))


def loads(runs) -> str:
    lo, hi = min(t['load'][0] for t in runs), max(t['load'][0] for t in runs)
    return f'{lo:.1f}' if len(runs) == 1 else f'{lo:.1f}-{hi:.1f}'


def median_cpu(runs, who: str) -> float:
    """Median over the runs of the CPU per period of the recorder, or of the other processes."""
    pick = (lambda n: n == 'recorder') if who == 'recorder' else (lambda n: n != 'recorder')
    return float(np.median([sum(c for n, c in t['cpu'].items() if pick(n)) for t in runs]))


def entries(runs) -> list[dict]:
    out = []
    for name, ts in runs.items():
        n = len(ts)
        where = 'at the outside driver' if name != 'simulated_composed' else 'plant odom write -> recorder receipt, bag'
        for key, label in (('latency', f'odom -> cmd_vel, {where}'), ('jitter', 'cmd_vel period')):
            for p in ('p50', 'p99', 'max'):
                value = median_of(ts, key, p) * 1e3
                target = f'< {TARGET_MS:g}' if p == 'p99' else None
                out.append(entry(f'robot_loop.{name}.{key}.{p}', value,
                                 f'ms ({label}; median of {n}; load {loads(ts)} before)',
                                 target, None if target is None else value < TARGET_MS))
        out.append(entry(f'robot_loop.{name}.first_answer', np.median([t['first_answer'] for t in ts]),
                         f's of scenario time: the first command that answers an odometry message '
                         f'(the reference starts at t = 0; median of {n})'))
        answered = float(np.median([t['answered'] / max(t['odoms'], 1) for t in ts]))
        out.append(entry(f'robot_loop.{name}.answered', answered,
                         f'odometry messages answered by a command / sent (median of {n})'))
        if 'cpu' in ts[0]:
            for who, label in (('nodes', 'the nodes\' processes'), ('recorder', 'the recorder')):
                if who == 'recorder' and 'recorder' not in ts[0]['cpu']:
                    continue  # --composed: the recorder is in the nodes' process
                out.append(entry(f'robot_loop.{name}.cpu_per_period.{who}',
                                 median_cpu(ts, who) * 1e6,
                                 f'us of CPU per 10 ms control period, {label} (median of {n})'))
        out.append(entry(f'robot_loop.{name}.load_before', np.median([t['load'][0] for t in ts]),
                         f'1-min load average before the runs (median; {loads(ts)})'))
    base = runs.get('processes')
    for name in runs:
        if base and name not in ('processes', 'simulated_composed'):
            out.append(entry(f'robot_loop.processes_over_{name}.cpu_per_period.nodes',
                             median_cpu(base, 'nodes') / median_cpu(runs[name], 'nodes'),
                             'x (nodes\' CPU per period, --processes / this, same invocation)'))
            out.append(entry(f'robot_loop.processes_over_{name}.latency.p50',
                             median_of(base, 'latency', 'p50') / median_of(runs[name], 'latency', 'p50'),
                             'x (latency p50, --processes / this, same invocation)'))
    return out


#: what ``make bench`` runs (run_all calls run() as it is): the old and the new default
QUICK = ('processes', 'processes_normal')


def run(rounds: int = 1, duration: float = DURATION, keep: Path | None = None,
        say=print, profile: bool = False, configs=QUICK) -> list[dict]:
    """``configs`` and the simulated case ``rounds`` times (about 20 s per run; the
    default, for run_all: the old and the new --no-plant default, about a minute), the
    figures."""
    root = Path(keep) if keep else Path(tempfile.mkdtemp(prefix='bench_robot_loop_'))
    root.mkdir(parents=True, exist_ok=True)
    try:
        say(f'  kernels loaded (or compiled) in {warm_kernels(root):.1f} s')
        for name in configs if profile else ():
            prof = root / f'profile_{name}'
            before = load()
            t = robot_run(root, f'profiled_{name}', CONFIGS[name], duration, env=profiled_env(prof))
            say_run(say, f'profiled_{name} (cProfile on: slower)', t, before, load())
            profile_summary(prof, say)
        runs = measure(root, rounds, duration, say, {c: CONFIGS[c] for c in configs})
        return entries(runs) if rounds > 0 else []
    finally:
        if not keep:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == '__main__':
    sys.path.insert(0, str(HERE))
    from run_all import format_table
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rounds', type=int, default=1, help='runs per configuration (default 1)')
    parser.add_argument('--duration', type=float, default=DURATION,
                        help=f'scenario seconds per run (default {DURATION:g})')
    parser.add_argument('--profile', action='store_true',
                        help='first a cProfiled --processes run: where the time goes per node')
    parser.add_argument('--out', type=Path, default=None,
                        help='keep the run directories here (default: a temporary one, removed)')
    parser.add_argument('--configs', nargs='*', choices=tuple(CONFIGS), default=tuple(CONFIGS),
                        help=f'the --no-plant configurations (default: all; run_all: '
                             f'{" ".join(QUICK)})')
    parser.add_argument('--driver-rt-priority', type=int, default=0,
                        help='SCHED_FIFO priority of the outside driver, as a ros2_control '
                             'driver runs (default 0: normal scheduling)')
    a = parser.parse_args()
    DRIVER['rt_priority'] = a.driver_rt_priority
    print(format_table(run(a.rounds, a.duration, a.out, profile=a.profile, configs=a.configs)))

"""The robot's loop at 100 Hz: odom -> cmd_vel latency and cmd_vel jitter at an outside driver.

Issue 25 item 3.  Each configuration is a real ``bringup --no-plant --config
config/real_robot.yaml --set scenario.dt_control=0.01`` (realtime, recorder on, FOSMC on
a 1 m circle anchored at the robot) beside an outside driver process
(``robot_loop_driver.py``: its own lag-and-integrator dynamics, /odom at 100 Hz stamped
with its own publish time, /cmd_vel received on an EventsExecutor).  Figures, from the
driver's own clock readings (one system clock for every process):

- latency: the driver's publish time of an /odom to its receipt (callback entry) of the
  command that answers it.  Matched by stamp: the error transform stamps its
  /tracking_error with the /odom stamp, and the controller computes one command per
  tracking error, so the command stamped c answers the odom whose stamp the latest
  /tracking_error written before c carries (write times from the bag).  ``dds``: the same
  to the DDS receive time of the command (before the driver's executor dispatches it).
- jitter: |period - 10 ms| of the commands the driver receives (receipt times); beside it
  the driver's own /odom period jitter, which the commands inherit (the controller answers
  each odom).
- hops (where the time goes), medians/p99 over the matched commands: odom publish ->
  /tracking_error write (DDS to error_transform + its callback), -> /cmd_vel write (DDS to
  the controller + its callback), -> driver receipt (DDS to the driver + its dispatch).

Samples: commands received from scenario t = 0.3 s to its end.  Configurations
(``CONFIGS``), interleaved round by round, so a busy spell of the shared machine hits them
all; ratios are taken between configurations of one invocation.  Also the composed
simulated case (``bringup --composed --mode realtime`` with our plant, paper scenario,
100 Hz control, 1 kHz plant), measured from its bag as bench_graph does.  The 1-minute
load average is printed before and after each run.  Target (issue 25): p99 < 1 ms of
both on a quiet machine (load average < 0.5 before the run).

``run()`` returns the figures; as a script: ``python benchmarks/bench_robot_loop.py
[--rounds N] [--duration S] [--out DIR]``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from diffbot_interception.testing.graph import GraphProcess, claim, start_bringup, watch

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
ROBOT_YAML = REPO / 'config' / 'real_robot.yaml'
PAPER_YAML = REPO / 'config' / 'paper_circle.yaml'
DOMAIN = claim()[0]
RATE = 100.0  # [Hz] odometry and control
PERIOD_NS = int(round(1e9 / RATE))
TARGET_MS = 1.0  # p99 latency and jitter (issue 25)
DURATION = 4.0  # [s] scenario per run
STARTUP = 5.0  # [s] bringup --startup-delay
SKIP_NS = 300_000_000  # commands before scenario t = 0.3 s are start-up
#: name -> bringup flags of the --no-plant configurations
CONFIGS = {'processes': ['--processes'], 'chain': ['--chain'], 'composed': ['--composed']}


def load() -> float:
    return os.getloadavg()[0]


def percentiles(a) -> dict:
    a = np.asarray(a, dtype=float)
    if a.size == 0:
        return {'p50': math.nan, 'p99': math.nan, 'max': math.nan}
    return {'p50': float(np.percentile(a, 50)), 'p99': float(np.percentile(a, 99)),
            'max': float(a.max())}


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


def loop_timing(odom, cmd, bag: Path, lo_ns: int, hi_ns: int) -> dict:
    """Latency, jitter and hops of one run (module docstring); times [s].

    ``odom``: {stamp: publish time} [ns] of the odometry; ``cmd``: rows (header stamp,
    receipt) [ns] of the commands as their receiver took them.
    """
    cmd = np.array(cmd, dtype=np.int64).reshape(-1, 2)
    cmd = cmd[(cmd[:, 1] >= lo_ns) & (cmd[:, 1] <= hi_ns)]
    e_stamp, e_write, _ = bag_series(bag, '/tracking_error')
    idx = np.searchsorted(e_write, cmd[:, 0], side='right') - 1
    seen, rows = set(), []
    for (c, recv), i in zip(cmd.tolist(), idx.tolist()):
        o = odom.get(int(e_stamp[i])) if i >= 0 else None
        if o is None or i in seen:
            continue  # before any error, not this odometry's, or a second command of one
        seen.add(i)
        rows.append((recv - o, int(e_write[i]) - o, c - int(e_write[i]), recv - c))
    r = np.array(rows, dtype=float).reshape(-1, 4) * 1e-9
    o_pub = np.sort(np.fromiter(odom.values(), dtype=np.int64))
    o_win = o_pub[(o_pub >= lo_ns - PERIOD_NS) & (o_pub <= hi_ns)]
    return {
        'latency': percentiles(r[:, 0]), 'hop_error_transform': percentiles(r[:, 1]),
        'hop_controller': percentiles(r[:, 2]), 'hop_receiver': percentiles(r[:, 3]),
        'jitter': percentiles(np.abs(np.diff(np.sort(cmd[:, 1])) - PERIOD_NS) * 1e-9),
        'odom_jitter': percentiles(np.abs(np.diff(o_win) - PERIOD_NS) * 1e-9),
        'commands': int(len(cmd)), 'matched': int(len(r)), 'odoms': int(len(o_win)),
    }


def scenario_start_ns(run_dir: Path) -> int:
    from diffbot_interception.core.params import load_config
    return int(round(load_config(run_dir / 'params.yaml').ros.start_time * 1e9))


def run_bringup(run_dir: Path, args, timeout: float) -> None:
    """bringup to its end; RuntimeError (with its log's end) unless it exits 0."""
    log = run_dir.parent / f'{run_dir.name}.bringup.txt'
    with start_bringup(run_dir, *args, domain=DOMAIN, log=log, cwd=REPO) as proc:
        if watch(proc, timeout) == 'timeout':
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
    """One --no-plant run beside the outside driver; loop_timing() of it."""
    run_dir = root / name
    out = root / f'{name}.driver.json'
    cmd = [sys.executable, str(HERE / 'robot_loop_driver.py'), '--out', str(out),
           '--seconds', str(STARTUP + duration + 60.0)]
    args = ['--no-plant', '--config', str(ROBOT_YAML), *flags, '--duration', str(duration),
            '--startup-delay', str(STARTUP), '--no-figures', '--set', 'scenario.dt_control=0.01']
    with GraphProcess(cmd, DOMAIN, log=root / f'{name}.driver.txt', env=env) as driver:
        run_bringup(run_dir, args, STARTUP + duration + 120.0)
        driver.stop()
    if not out.exists():
        raise RuntimeError(f'the driver wrote no {out}: {(root / f"{name}.driver.txt").read_text()}')
    t0 = scenario_start_ns(run_dir)
    data = json.loads(out.read_text())
    return loop_timing({t: t for t in data['odom']}, data['cmd'], run_dir / 'bag',
                       t0 + SKIP_NS, t0 + int(duration * 1e9))


def simulated_run(root: Path, name: str, duration: float) -> dict:
    """The composed simulated case: our plant's /odom write times and the recorder's
    receipt of /cmd_vel, from the bag (no outside process there to time it)."""
    run_dir = root / name
    run_bringup(run_dir, ['--composed', '--mode', 'realtime', '--config', str(PAPER_YAML),
                          '--duration', str(duration), '--startup-delay', str(STARTUP),
                          '--no-figures', '--set', 'scenario.dt_control=0.01',
                          'scenario.dt_plant=0.001', f'ros.odom_rate={RATE:g}'],
                STARTUP + duration + 120.0)
    o_stamp, o_write, _ = bag_series(run_dir / 'bag', '/odom')
    odom = {}
    for stamp, write in zip(o_stamp.tolist(), o_write.tolist()):
        odom.setdefault(stamp, write)
    c_stamp, _, c_recv = bag_series(run_dir / 'bag', '/cmd_vel')
    cmd = np.stack([c_stamp, c_recv], axis=1)
    t0 = scenario_start_ns(run_dir)
    return loop_timing(odom, cmd, run_dir / 'bag', t0 + SKIP_NS, t0 + int(duration * 1e9))


def say_run(say, name: str, t: dict, before: float, after: float) -> None:
    hops = ''.join(f', {k[4:]} {ms(t[k])}' for k in ('hop_error_transform', 'hop_controller',
                                                        'hop_receiver'))
    say(f'  {name}: load {before:.2f} -> {after:.2f}; {t["matched"]}/{t["commands"]} commands '
        f'matched; p50/p99/max [ms] latency {ms(t["latency"])}, jitter {ms(t["jitter"])}, '
        f'odom jitter {ms(t["odom_jitter"])}; hops{hops[1:]}')


# ----------------------------------------------------------------------------- profile

PROFILED = ('_on_odom', '_on_reference', '_on_error', '_on_timer', '_on_cmd', 'publish',
            'command', 'tracking_error_aim', 'control', 'limit_command', 'pose_twist', 'offer',
            'counted', 'apply', '_on_message', 'write', 'unicycle_arc', 'cdr_view')


def profile_summary(prof_dir: Path, say) -> None:
    """Per process: cumulative time per call [us] of the loop's callbacks (cProfile; it
    inflates Python calls several-fold, so read them as shares) and CPU per process."""
    import pstats
    for path in sorted(prof_dir.glob('*.prof')):
        stats = pstats.Stats(str(path)).stats
        cpu = json.loads(path.with_suffix('.json').read_text())['cpu']
        rows = []
        for (fname, line, func), (_, calls, tot, cum, _) in stats.items():
            if func in PROFILED and 'diffbot_interception' in fname and calls >= 50:
                short = fname.split('diffbot_interception/')[-1]
                rows.append((cum / calls * 1e6, f'{short}:{line} {func}', calls, tot / calls * 1e6))
        say(f'  profile {path.stem}: CPU {cpu:.2f} s')
        for per, where, calls, own in sorted(rows, reverse=True)[:12]:
            say(f'      {per:8.1f} us/call (own {own:6.1f})  x{calls:<6d} {where}')


def profiled_env(prof_dir: Path) -> dict:
    """The environment that makes every process of a run write a cProfile (bench_profile's
    sitecustomize) into ``prof_dir``."""
    from bench_profile import SITE
    site = prof_dir / 'site'
    site.mkdir(parents=True, exist_ok=True)
    (site / 'sitecustomize.py').write_text(SITE)
    path = os.pathsep.join(p for p in (str(site), os.environ.get('PYTHONPATH', '')) if p)
    return dict(os.environ, PYTHONPATH=path, DIFFBOT_PROFILE_DIR=str(prof_dir),
                DIFFBOT_PROFILE_CPROFILE='1')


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
                                 f'ms ({label}; median of {n}; load {ts[0]["load"][0]:.1f})',
                                 target, None if target is None else value < TARGET_MS))
        out.append(entry(f'robot_loop.{name}.load_before', ts[0]['load'][0], '1-min load average'))
    base = runs.get('processes')
    for name in runs:
        if base and name not in ('processes', 'simulated_composed'):
            out.append(entry(f'robot_loop.processes_over_{name}.latency.p50',
                             median_of(base, 'latency', 'p50') / median_of(runs[name], 'latency', 'p50'),
                             'x (latency p50, --processes / this, same invocation)'))
    return out


def run(rounds: int = 1, duration: float = DURATION, keep: Path | None = None,
        say=print, profile: bool = False, configs=tuple(CONFIGS)) -> list[dict]:
    """Every configuration ``rounds`` times (about 20 s per run), the figures."""
    root = Path(keep) if keep else Path(tempfile.mkdtemp(prefix='bench_robot_loop_'))
    root.mkdir(parents=True, exist_ok=True)
    try:
        say(f'  kernels loaded (or compiled) in {warm_kernels(root):.1f} s')
        if profile:
            prof = root / 'profile'
            t = robot_run(root, 'profiled_processes', CONFIGS['processes'], duration,
                          env=profiled_env(prof))
            say_run(say, 'profiled_processes (cProfile on: slower)', t, load(), load())
            profile_summary(prof, say)
        return entries(measure(root, rounds, duration, say, {c: CONFIGS[c] for c in configs}))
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
                        help='the --no-plant configurations (default: all)')
    a = parser.parse_args()
    print(format_table(run(a.rounds, a.duration, a.out, profile=a.profile, configs=a.configs)))

"""ROS graph benchmark: lockstep stepping rate, realtime jitter and latency, realtime vs lockstep J.

Every figure comes from real ``bringup`` runs (composed, the default, and ``--processes``
where named; Fast DDS, ROS_DOMAIN_ID
``DOMAIN``, localhost discovery) on the paper scenario (config/paper_circle.yaml), dt_plant 1 ms.
The machine is shared: rates are medians of several runs, configurations interleaved, and
each ratio is taken between figures of this one invocation.

1. Lockstep control steps per wall-clock second at 100 Hz control (dt_control 10 ms) and
   1 kHz (1 ms), with the recorder (as ``make run``) and without it (``--no-record``), 1000
   control steps per run.  With the recorder: from the bag, the log (= DDS receive) times
   of /odom and the steps between their stamps.  Without it: the same from a best-effort
   /clock subscriber in this process (DDS receive timestamps; steps counted from the
   stamps, so a lost sample changes nothing).  The first ``SKIP_STEPS`` steps are start-up
   (the plant re-sends step 0, and often step 1, every ``ros.lockstep_resend`` until the
   whole graph is matched) and, with shutdown, outside the interval.  Median of ``ROUNDS``
   runs.  Targets: >= 1000 control steps/s at 100 Hz; >= 3000 at 1 kHz with the recorder
   (issue 14; moonshot 5000).  1 kHz runs both composed and as processes, interleaved.
2. Realtime (``--mode realtime``, 100 Hz control, 1 kHz plant, paper scenario), from the
   bag: control-period jitter |period - 1/rate| of /cmd_vel, from its publish times (DDS
   source timestamp = when the controller wrote it) and from its log times (when the
   recorder's subscriber received it), and of /odom (the plant's timer, for comparison);
   end-to-end latency odom -> cmd_vel: each /cmd_vel is matched to the latest
   /tracking_error written before it (the controller computes a command on each fresh
   tracking error), that error to the /odom of the same stamp (the error transform stamps
   its output with the odom stamp); latency = cmd_vel write time - odom write time (and
   cmd_vel receive time - odom write time).  One system clock for all processes.  Samples:
   what was written in [t0 + 0.1 s, t0 + T].  Each percentile is the median over the runs.
   Targets (issue 14): p99 jitter < 1 ms and p99 odom -> cmd_vel latency < 1 ms at 100 Hz,
   composed (3 runs) and as processes (3 runs).
3. J_ITSE (own) of realtime vs lockstep on the paper scenario at 100 Hz and 200 Hz control,
   1 kHz plant, recomputed from each bag's complete /tracking_error series (the ITSE sum of
   core.metrics), next to bringup's metrics.json and the offline simulator.  In realtime
   the controller commands on each /odom, at ``ros.odom_rate``, so the runs set
   ``ros.odom_rate = 1/dt_control``.  Criterion (issue 3): realtime J within 10 % of
   lockstep J.  FOSMC with the paper's gains chatters at 100 Hz; hence 200 Hz as well.

``run()`` returns ``[{"name", "value", "unit", "target", "meets"}, ...]``; as a script it
prints per-run details and the table (``--out DIR`` keeps the run directories).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from diffbot_interception.testing.graph import claim, start_bringup, watch
from diffbot_interception.testing.listener import Listener

REPO = Path(__file__).resolve().parents[1]
PAPER_YAML = REPO / 'config' / 'paper_circle.yaml'
DOMAIN = claim()[0]   # a domain id no other process holds (testing.domains)
ROUNDS = 3            # lockstep rate runs per configuration
RT_RUNS = {0.01: 3, 0.005: 1}         # realtime runs per control period
LS_DURATION = {0.01: 10.0, 0.001: 1.0}  # simulated s per lockstep rate run: 1000 steps each
RATE_TARGET = {0.01: 1000.0, 0.001: 3000.0}  # control steps per wall second (issue 14: 1 kHz
#                                             with the recorder >= 3000, moonshot 5000)
JITTER_TARGET = 1e-3  # [s], p99 of the cmd_vel period at 100 Hz (issue 14)
LATENCY_TARGET = 1e-3  # [s], p99 odom -> cmd_vel at 100 Hz (issue 14)
MODES = ('composed', 'processes')  # bringup --composed (default) / --processes
J_TOLERANCE = 0.10    # realtime J within 10 % of lockstep J
RUN_TIMEOUT = 180.0   # [s] per bringup run
SKIP_STEPS = 5        # lockstep start-up steps left out of the rate


# ----------------------------------------------------------------------------- running bringup

def bringup(out: Path, args, spin=None, timeout=RUN_TIMEOUT, **kwargs) -> dict:
    """Run bringup to its end; ``spin(seconds)`` (a Listener) is called while it runs.

    The harness (diffbot_interception.testing.graph) tracks every process bringup
    started and ends any still there at the end (SIGINT first, as Ctrl-C would).
    ``kwargs`` go to the harness's GraphProcess (``env``...).  Returns ``{'rc', 'wall', 'stdout'}``.
    """
    out.parent.mkdir(parents=True, exist_ok=True)
    log_path = out.parent / f'{out.name}.bringup.txt'
    t0 = time.monotonic()
    with start_bringup(out, *args, domain=DOMAIN, log=log_path, cwd=REPO, **kwargs) as proc:
        if watch(proc, timeout, tick=spin) == 'timeout':
            raise TimeoutError(f'bringup {" ".join(args)} ran longer than {timeout} s')
    wall = time.monotonic() - t0
    text = log_path.read_text(errors='replace')
    if proc.returncode != 0:
        raise RuntimeError(f'bringup {" ".join(args)} exited {proc.returncode}:\n{text[-2000:]}')
    if proc.outlived:
        print(f'  WARNING: {len(proc.outlived)} node process(es) outlived bringup and were '
              f'killed: {[p.pid for p in proc.outlived]}', flush=True)
    return {'rc': proc.returncode, 'wall': wall, 'stdout': text}


class ClockListener:
    """A best-effort /clock subscriber in this process: (stamp, DDS receive time) pairs."""

    def __init__(self):
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from nav_msgs.msg import Odometry
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        self.listener = Listener(DOMAIN)
        self.samples = []
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                         history=HistoryPolicy.KEEP_LAST)
        self.listener.node.create_subscription(Clock, '/clock', self._on_clock, qos)
        # listen on every topic the plant's start gate counts, so that with
        # ros.wait_for_subscribers = 1 the graph waits for this listener too
        for topic, kind in (('/odom', Odometry), ('/reference', Odometry),
                            ('/tracking_error', PoseStamped), ('/cmd_vel', TwistStamped),
                            ('/wheel_states', JointState), ('/perturbation', TwistStamped)):
            self.listener.node.create_subscription(kind, topic, lambda _m: None, qos)

    def _on_clock(self, msg, info) -> None:
        self.samples.append((msg.clock.sec * 1_000_000_000 + msg.clock.nanosec,
                             info['received_timestamp'] or time.time_ns()))

    def spin(self, seconds: float) -> None:
        self.listener.spin_for(seconds)

    def take(self):
        samples, self.samples = self.samples, []
        return samples

    def close(self) -> None:
        self.listener.close()


# ----------------------------------------------------------------------------- reading bags

def _stamp(msg) -> int:
    s = msg.header.stamp
    return s.sec * 1_000_000_000 + s.nanosec


def bag_times(bag, topic, need_stamp=True):
    """(stamp, log time, publish time) int64 arrays of ``topic``, in log-time order."""
    from diffbot_interception.wire.bag_messages import iter_decoded
    rows = []
    for item in iter_decoded(bag, [topic]):
        stamp = _stamp(item.msg) if need_stamp else 0
        rows.append((stamp, item.log_time_ns, item.publish_time_ns))
    a = np.array(rows, dtype=np.int64).reshape(-1, 3)
    return a[:, 0], a[:, 1], a[:, 2]


def first_per_stamp(stamps, times):
    """Keep the first occurrence of each stamp (lockstep re-sends repeat a step)."""
    _, idx = np.unique(stamps, return_index=True)
    idx = np.sort(idx)
    return stamps[idx], times[idx]


def stepping_rate(stamps, recv, dt_control) -> dict:
    """Control steps per wall second from step ``SKIP_STEPS`` to the last (and from 10 % on).

    The first steps are start-up: the plant re-sends step 0 every ``ros.lockstep_resend``
    until the graph answers, and step 1 when the reference published ahead at the first
    tick went out before the subscribers matched.  ``stalls``: later steps that waited
    for a re-send (gap >= 0.4 s).
    """
    stamps, recv = first_per_stamp(np.asarray(stamps, np.int64), np.asarray(recv, np.int64))
    order = np.argsort(stamps)
    stamps, recv = stamps[order][SKIP_STEPS:], recv[order][SKIP_STEPS:]
    dtc = int(round(dt_control * 1e9))
    steps = (stamps[-1] - stamps[0]) / dtc
    wall = (recv[-1] - recv[0]) * 1e-9
    k = len(stamps) // 10
    steady = (stamps[-1] - stamps[k]) / dtc / ((recv[-1] - recv[k]) * 1e-9)
    gaps = np.diff(recv) * 1e-9
    return {'rate': steps / wall, 'steady': steady, 'steps': int(steps), 'wall': wall,
            'max_gap': float(gaps.max()) if len(gaps) else math.nan,
            'stalls': int(np.sum(gaps >= 0.4)),
            'samples': int(len(stamps))}


def tracking_error_J(bag, cfg):
    """(J_ITSE own, t of the first sample) from the bag's /tracking_error (core.metrics.itse)."""
    from diffbot_interception.core.metrics import itse
    from diffbot_interception.wire.bag_messages import iter_decoded
    from diffbot_interception.wire.messages import yaw_from_quaternion
    t0 = 0 if cfg.ros.mode == 'lockstep' else int(round(cfg.ros.start_time * 1e9))
    rows = {}
    for _, msg, _, _ in iter_decoded(bag, ["/tracking_error"]):
        s = _stamp(msg)
        if s >= t0:
            rows.setdefault(s, (msg.pose.position.x, msg.pose.position.y,
                                yaw_from_quaternion(msg.pose.orientation)))
    stamps = np.array(sorted(rows), dtype=np.int64)
    err = np.array([rows[s] for s in stamps], dtype=float)
    return itse((stamps - t0) * 1e-9, err, cfg.scenario.duration), (stamps[0] - t0) * 1e-9


def metrics_J(run_dir: Path) -> float:
    runs = json.loads((run_dir / 'metrics.json').read_text())['runs']
    return float(runs[0]['J_itse_own'])


def run_config(run_dir: Path):
    from diffbot_interception.core.params import load_config
    return load_config(run_dir / 'params.yaml')


def recording_losses(run_dir: Path) -> dict:
    """{topic: (published, in the bag)} where the bag holds fewer than the nodes sent."""
    import re

    from diffbot_interception.bag.reader import topic_counts
    published = {}
    for log in (run_dir / 'logs').glob('*.log'):
        for line in log.read_text(errors='replace').splitlines():
            m = re.search(r'\bpublished: (.*)$', line)
            if m and m.group(1).strip():
                for item in m.group(1).split(','):
                    topic, _, n = item.strip().partition('=')
                    published['/' + topic.lstrip('/')] = int(n)
    counts = topic_counts(run_dir / 'bag')
    return {t: (n, counts.get(t, 0)) for t, n in sorted(published.items()) if counts.get(t, 0) < n}


# ----------------------------------------------------------------------------- realtime figures

def _percentiles(a) -> dict:
    a = np.asarray(a, dtype=float)
    if a.size == 0:
        return {'p50': math.nan, 'p99': math.nan, 'max': math.nan}
    return {'p50': float(np.percentile(a, 50)), 'p99': float(np.percentile(a, 99)),
            'max': float(a.max())}


def realtime_timing(bag, cfg) -> dict:
    """Jitter of /cmd_vel (and /odom) periods, odom -> cmd_vel latency (module docstring)."""
    period = 1.0 / cfg.ros.odom_rate  # the controller commands on each tracking error
    t0 = int(round(cfg.ros.start_time * 1e9))
    end = t0 + int(round(cfg.scenario.duration * 1e9))
    lo = t0 + 100_000_000
    _, c_log, c_pub = bag_times(bag, '/cmd_vel', need_stamp=False)
    keep = (c_pub >= lo) & (c_pub <= end)
    c_log, c_pub = c_log[keep], c_pub[keep]
    e_stamp, _, e_pub = bag_times(bag, '/tracking_error')
    o_stamp, _, o_pub = bag_times(bag, '/odom')
    _, _, r_pub = bag_times(bag, '/reference', need_stamp=False)
    odom_pub = {}
    for stamp, pub in zip(o_stamp.tolist(), o_pub.tolist()):
        odom_pub.setdefault(stamp, pub)  # the first /odom of a stamp
    o_win = np.sort(o_pub[(o_pub >= lo) & (o_pub <= end)])
    r_win = np.sort(r_pub[(r_pub >= lo) & (r_pub <= end)])
    order = np.argsort(e_pub)
    e_pub, e_stamp = e_pub[order], e_stamp[order]
    idx = np.searchsorted(e_pub, c_pub, side='right') - 1  # the latest error written before
    lat_pub, lat_recv, matched = [], [], []
    for i, cp, cl in zip(idx, c_pub, c_log):
        op = odom_pub.get(int(e_stamp[i])) if i >= 0 else None
        if op is None:
            continue
        lat_pub.append((cp - op) * 1e-9)
        lat_recv.append((cl - op) * 1e-9)
        matched.append(int(i))
    return {
        'jitter_pub': _percentiles(np.abs(np.diff(np.sort(c_pub)) * 1e-9 - period)),
        'jitter_recv': _percentiles(np.abs(np.diff(np.sort(c_log)) * 1e-9 - period)),
        'odom_jitter_pub': _percentiles(np.abs(np.diff(o_win) * 1e-9 - period)),
        'latency_pub': _percentiles(lat_pub), 'latency_recv': _percentiles(lat_recv),
        'commands': int(len(c_pub)), 'matched': len(matched),
        'duplicates': len(matched) - len(set(matched)),
        'mean_period': float(np.mean(np.diff(np.sort(c_pub))) * 1e-9),
        # the reference node's timer does not depend on the loop: a long gap in its output
        # means the whole machine stalled (shared cores), not the graph
        'reference_max_gap': float(np.diff(r_win).max() * 1e-9) if len(r_win) > 1 else math.nan,
    }


# ----------------------------------------------------------------------------- the benchmark

def entry(name, value, unit, target=None, meets=None):
    return {'name': name, 'value': None if value is None else float(value), 'unit': unit,
            'target': target, 'meets': meets}


def offline_J(dt_control: float) -> float:
    from diffbot_interception.core.params import load_config
    from diffbot_interception.core.simulate import cost
    cfg = load_config(PAPER_YAML, {'scenario.dt_control': dt_control, 'scenario.dt_plant': 0.001})
    return float(cost(cfg, (), None)[0])


def _hz(dt):
    return {0.01: '100Hz', 0.005: '200Hz', 0.001: '1kHz'}[dt]


def _ms(p):
    return '/'.join(f'{p[k] * 1e3:.2f}' for k in ('p50', 'p99', 'max'))


def lockstep_rate_run(root: Path, dt: float, rec: bool, r: int, say, mode='composed') -> dict:
    """One lockstep run for the stepping rate; returns stepping_rate() plus the run dir."""
    name = f'ls_{_hz(dt)}_{"rec" if rec else "norec"}_{mode}_{r}'
    args = [f'--{mode}', '--set', f'scenario.dt_control={dt}', 'scenario.dt_plant=0.001']
    args += [] if rec else ['ros.wait_for_subscribers=1']  # wait for this process's listener
    args += ['--duration', str(LS_DURATION[dt])] + ([] if rec else ['--no-record'])
    if rec:
        res = bringup(root / name, args)
        stamps, recv, _ = bag_times(root / name / 'bag', '/odom')
    else:
        listener = ClockListener()  # fresh per run: nothing queued from an earlier graph
        try:
            res = bringup(root / name, args, spin=listener.spin)
            listener.spin(0.2)
            samples = listener.take()
        finally:
            listener.close()
        stamps, recv = (np.array([s[i] for s in samples], np.int64) for i in (0, 1))
    m = stepping_rate(stamps, recv, dt)
    m['dir'] = root / name
    lost = recording_losses(root / name) if rec else {}
    say(f'  {name}: {m["rate"]:6.1f} control steps/s (from 10 %: {m["steady"]:6.1f}), '
        f'{m["steps"]} steps in {m["wall"]:.2f} s, longest gap {m["max_gap"] * 1e3:.0f} ms, '
        f'{m["stalls"]} re-send stalls; '
        f'bringup wall {res["wall"]:.1f} s'
        + (f'; bag lacks {", ".join(f"{t} {b}/{p}" for t, (p, b) in lost.items())}' if lost else ''))
    return m


def realtime_run(root: Path, dt: float, i: int, say, mode='composed') -> dict:
    name = f'rt_{_hz(dt)}_{mode}_{i}'
    bringup(root / name, [f'--{mode}', '--mode', 'realtime', '--set', f'scenario.dt_control={dt}',
                          'scenario.dt_plant=0.001', f'ros.odom_rate={round(1.0 / dt)}'])
    cfg = run_config(root / name)
    timing = realtime_timing(root / name / 'bag', cfg)
    j_bag, _ = tracking_error_J(root / name / 'bag', cfg)
    res = {'dir': root / name, 'timing': timing, 'J_metrics': metrics_J(root / name), 'J_bag': j_bag}
    stall = timing['reference_max_gap']
    say(f'  {name}: {timing["commands"]} commands, mean period {timing["mean_period"] * 1e3:.3f} ms; '
        f'jitter p50/p99/max [ms] cmd_vel write {_ms(timing["jitter_pub"])}, receive '
        f'{_ms(timing["jitter_recv"])}, odom write {_ms(timing["odom_jitter_pub"])}; latency '
        f'odom->cmd_vel write {_ms(timing["latency_pub"])}, ->received {_ms(timing["latency_recv"])} '
        f'({timing["matched"]} matched, {timing["duplicates"]} to an already matched error); '
        f'J {j_bag:.4f} (metrics.json {res["J_metrics"]:.4f}); longest /reference gap '
        f'{stall * 1e3:.0f} ms' + ('  <- the machine stalled (shared cores)' if stall > 0.05 else ''))
    return res


def measure(root: Path, say):
    """Every bringup run of the benchmark, configurations interleaved (a busy spell hits all).

    Returns (lockstep rates ``{(dt, recorded): [stepping_rate dicts]}``, the lockstep run
    directories for J ``{dt: dir}``, realtime runs ``{dt: [realtime_run dicts]}``).
    """
    rates = {}
    for r in range(ROUNDS):
        for dt in (0.01, 0.001):
            for rec in (True, False):
                for mode in MODES if dt == 0.001 else MODES[:1]:
                    rates.setdefault((dt, rec, mode), []).append(
                        lockstep_rate_run(root, dt, rec, r, say, mode))
    ls_dirs = {0.01: rates[(0.01, True, 'composed')][0]['dir']}  # the full 10 s scenario, 100 Hz
    name = 'ls_200Hz_rec'
    bringup(root / name, ['--set', 'scenario.dt_control=0.005', 'scenario.dt_plant=0.001'])
    ls_dirs[0.005] = root / name
    rt = {dt: [realtime_run(root, dt, i, say) for i in range(n)] for dt, n in RT_RUNS.items()}
    rt[(0.01, 'processes')] = [realtime_run(root, 0.01, i, say, 'processes')
                               for i in range(RT_RUNS[0.01])]
    return rates, ls_dirs, rt


def rate_entries(rates) -> list[dict]:
    """Lockstep steps per second (median), realtime factor, with/without recorder ratio."""
    out = []
    med = {k: statistics.median(m['rate'] for m in runs) for k, runs in rates.items()}
    for (dt, rec, mode), runs in rates.items():
        tag = f'{_hz(dt)}.{"record" if rec else "no_record"}.{mode}'
        src = '/odom log times in the bag' if rec else '/clock received in this process'
        target = RATE_TARGET[dt] if rec or dt == 0.01 else None
        out.append(entry(f'graph.lockstep.steps_per_s.{tag}', med[(dt, rec, mode)],
                         f'control steps/s (median of {len(runs)}; {src})',
                         None if target is None else f'>= {target:.0f}',
                         None if target is None else med[(dt, rec, mode)] >= target))
        out.append(entry(f'graph.lockstep.realtime_factor.{tag}', med[(dt, rec, mode)] * dt,
                         'simulated s per wall s'))
    for (dt, rec, mode) in rates:
        if rec and (dt, False, mode) in med:
            out.append(entry(f'graph.lockstep.record_over_no_record.{_hz(dt)}.{mode}',
                             med[(dt, True, mode)] / med[(dt, False, mode)],
                             'x (rate with the recorder / without)'))
    if (0.001, True, 'processes') in med:
        out.append(entry('graph.lockstep.composed_over_processes.1kHz.record',
                         med[(0.001, True, 'composed')] / med[(0.001, True, 'processes')],
                         'x (A/B in this run, interleaved)'))
    return out


REALTIME_LABELS = (('jitter_pub', 'cmd_vel period jitter, write times'),
                   ('jitter_recv', 'cmd_vel period jitter, receive times'),
                   ('odom_jitter_pub', '/odom period jitter, write times (plant timer)'),
                   ('latency_pub', 'odom write -> cmd_vel write'),
                   ('latency_recv', 'odom write -> cmd_vel received'))


def realtime_entries(rt) -> list[dict]:
    """Jitter and latency percentiles [ms], each the median over the realtime runs."""
    out = []
    for key_dt, runs in rt.items():
        dt, mode = key_dt if isinstance(key_dt, tuple) else (key_dt, 'composed')
        for key, label in REALTIME_LABELS:
            for p in ('p50', 'p99', 'max'):
                value = statistics.median(r['timing'][key][p] for r in runs) * 1e3
                target = meets = None
                limit = {'jitter_pub': JITTER_TARGET, 'jitter_recv': JITTER_TARGET,
                         'latency_pub': LATENCY_TARGET}.get(key)
                if limit is not None and p == 'p99' and dt == 0.01:
                    target, meets = f'< {limit * 1e3:g}', value < limit * 1e3
                out.append(entry(f'graph.realtime.{_hz(dt)}.{mode}.{key}.{p}', value,
                                 f'ms ({label}; median of {len(runs)})', target, meets))
    return out


def j_entries(ls_dirs, rt, say) -> list[dict]:
    """J_ITSE of realtime vs lockstep (bags and metrics.json) beside the offline simulator."""
    out = []
    for dt in (0.01, 0.005):
        hz, ls_dir = _hz(dt), ls_dirs[dt]
        j_ls_bag, _ = tracking_error_J(ls_dir / 'bag', run_config(ls_dir))
        j_ls_metrics = metrics_J(ls_dir)
        j_rt_bag = statistics.median(r['J_bag'] for r in rt[dt])
        j_rt_metrics = statistics.median(r['J_metrics'] for r in rt[dt])
        lost = recording_losses(ls_dir)
        if lost and abs(j_ls_metrics - j_ls_bag) > 1e-9 * j_ls_bag:
            say(f'  NOTE {ls_dir.name}: the bag lacks the start of '
                f'{", ".join(f"{t} ({b}/{p})" for t, (p, b) in lost.items())}, and bringup\'s '
                f'metrics.json J ({j_ls_metrics:.4f}) is computed from the first recorded '
                f'/reference on (report.align), not over the whole run ({j_ls_bag:.4f})')
        ratio = j_rt_bag / j_ls_bag
        n = len(rt[dt])
        out += [
            entry(f'graph.J.{hz}.offline_simulator', offline_J(dt), 'J_ITSE own (diffbot simulate kernel)'),
            entry(f'graph.J.{hz}.lockstep', j_ls_bag, 'J_ITSE own (bag /tracking_error)'),
            entry(f'graph.J.{hz}.lockstep.metrics_json', j_ls_metrics, 'J_ITSE own (bringup metrics.json)'),
            entry(f'graph.J.{hz}.realtime', j_rt_bag, f'J_ITSE own (bag /tracking_error; median of {n})'),
            entry(f'graph.J.{hz}.realtime.metrics_json', j_rt_metrics,
                  f'J_ITSE own (bringup metrics.json; median of {n})'),
            entry(f'graph.J.{hz}.realtime_over_lockstep', ratio, 'x (bags\' /tracking_error, both sides)',
                  f'within {J_TOLERANCE:.0%}', abs(ratio - 1.0) <= J_TOLERANCE),
        ]
        say(f'  J {hz}: realtime runs ' + ', '.join(f'{r["J_bag"]:.4f}' for r in rt[dt])
            + f'; lockstep {j_ls_bag:.4f}')
    return out


def run(keep: Path | None = None, say=print) -> list[dict]:
    """Run every measurement (~4 minutes), print per-run details with ``say``, return the figures."""
    root = Path(keep) if keep else Path(tempfile.mkdtemp(prefix='bench_graph_'))
    load0 = os.getloadavg()[0]
    t_start = time.monotonic()
    rates, ls_dirs, rt = measure(root, say)
    elapsed = time.monotonic() - t_start
    out = rate_entries(rates) + realtime_entries(rt) + j_entries(ls_dirs, rt, say)
    out.append(entry('graph.benchmark_wall_time', elapsed, 's'))
    out.append(entry('machine.load_average_1min', load0, 'runnable processes at start'))
    say(f'  NOTE: FOSMC with the paper\'s gains chatters at 100 Hz control. Offline (the kernel '
        f'of diffbot simulate, interception strategy, dt_plant 1 ms): J = {offline_J(0.01):.4f} '
        f'at dt_control 10 ms, {offline_J(0.005):.4f} at 5 ms, {offline_J(0.001):.4f} at 1 ms; '
        f'hence the 200 Hz figures.')
    if keep:
        say(f'  run directories kept in {root}')
    else:
        shutil.rmtree(root, ignore_errors=True)
    return out


if __name__ == '__main__':
    from run_all import format_table  # the one table of every benchmark
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', type=Path, default=None,
                        help='keep the run directories here (default: a temporary directory, removed)')
    args = parser.parse_args()
    print(format_table(run(args.out)))

"""Where a lockstep step's time goes: CPU per process and a cProfile breakdown, both modes.

Real ``bringup`` runs of the paper scenario at 1 kHz control with the recorder, composed
(one process) and ``--processes`` (one per node), with rclpy's EventsExecutor and with
its SingleThreadedExecutor (``DIFFBOT_EXECUTOR``).  Every process of a run (bringup, the
nodes) loads a ``sitecustomize`` of this benchmark (``PYTHONPATH``) that records, at
exit, its CPU time (``time.process_time``: all its threads, DDS ones included) and,
when asked, a cProfile of its main thread.  Each configuration runs ``SHORT`` and
``LONG`` simulated seconds and the figures are the differences divided by the
difference in steps, so start-up, discovery, the start gate and shutdown cancel out.

Categories of the profile (tottime of the functions, per step, summed over the graph's
processes, bringup's own supervision left out): the executor's C++
(dispatch, rmw take, CDR -> C, waiting), rosidl message classes (Python constructors
and field setters, also called by C when a message is converted to Python), publish
(Python -> C, CDR, the DDS write and in-process delivery), the recorder (node, bag
writer, mcap), rclpy's Python layer (time source, clocks, logging), our node code
(nodes, messages, core), time.sleep (the controller's shutdown pause), other.  cProfile inflates Python calls
several-fold, so the
shares are indicative; the steps/s figures come from runs without the profiler.
Beside them: rclpy's serialize/deserialize of one step's messages, without DDS.
"""
from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

from bench_graph import bag_times, bringup, entry, stepping_rate

SHORT, LONG = 1.0, 3.0  # simulated s per run: 1000 and 3000 steps at 1 kHz
SITE = '''
import atexit, json, os, sys, time
_dir = os.environ.get('DIFFBOT_PROFILE_DIR')
if _dir:
    _prof = None
    if os.environ.get('DIFFBOT_PROFILE_CPROFILE'):
        import cProfile
        _prof = cProfile.Profile()
        _prof.enable()
    def _dump():
        name = next((a for a in sys.argv if 'diffbot_interception' in a), sys.argv[0])
        name = os.path.basename(name).removesuffix('.py').removesuffix('_node')
        stem = os.path.join(_dir, f'{name}.{os.getpid()}')
        with open(stem + '.json', 'w') as fh:
            json.dump({'name': name, 'cpu': time.process_time()}, fh)
        if _prof is not None:
            _prof.disable()
            _prof.dump_stats(stem + '.prof')
    atexit.register(_dump)
'''
CATEGORIES = (
    ('idle_sleep', lambda f, n: 'time.sleep' in n),
    ('executor', lambda f, n: 'spin_until_future_complete' in n or 'spin_once' in n),
    ('message_classes', lambda f, n: '_msgs/msg/' in f or 'builtin_interfaces/msg' in f),
    ('publish', lambda f, n: f == '~' and 'publish' in n),
    ('recorder', lambda f, n: 'recorder_node' in f or 'recorder_topics' in f or '/bag/' in f
     or '/mcap/' in f or 'zstd' in n or 'compress' in n),
    ('rclpy_python', lambda f, n: '/rclpy/' in f),
    ('our_nodes', lambda f, n: '/diffbot_interception/' in f),
)


def category(filename: str, name: str) -> str:
    return next((c for c, test in CATEGORIES if test(filename, name)), 'other')


def profile_categories(paths) -> dict:
    """{category: seconds of tottime} summed over the cProfile files ``paths``."""
    import pstats
    out = {}
    for path in paths:
        for (fname, _, name), row in pstats.Stats(str(path)).stats.items():
            key = category(fname, name if fname != '~' else name)
            out[key] = out.get(key, 0.0) + row[2]
    return out


def one_run(root: Path, tag: str, config, duration: float, prof: bool):
    """One bringup run; returns ({process name: CPU s}, {category: s} or {}, rate dict)."""
    mode, executor, decode = config
    site, pdir = root / 'site', root / f'{tag}.prof'
    pdir.mkdir(parents=True)
    env = dict(os.environ, PYTHONPATH=f'{site}{os.pathsep}{os.environ.get("PYTHONPATH", "")}',
               DIFFBOT_PROFILE_DIR=str(pdir), DIFFBOT_EXECUTOR=executor, DIFFBOT_DECODE=decode)
    if prof:
        env['DIFFBOT_PROFILE_CPROFILE'] = '1'
    args = [f'--{mode}', '--duration', str(duration), '--no-figures',
            '--set', 'scenario.dt_control=0.001', 'scenario.dt_plant=0.001']
    bringup(root / tag, args, env=env)
    cpu = {}
    for path in pdir.glob('*.json'):
        d = json.loads(path.read_text())
        cpu[d['name']] = cpu.get(d['name'], 0.0) + d['cpu']
    graph = [p for p in sorted(pdir.glob('*.prof')) if not p.name.startswith('bringup.')]
    cats = profile_categories(graph) if prof else {}  # the graph's processes, not bringup
    stamps, recv, _ = bag_times(root / tag / 'bag', '/odom')
    return cpu, cats, stepping_rate(stamps, recv, 0.001)


def per_step(long, short, steps) -> dict:
    return {k: (long.get(k, 0.0) - short.get(k, 0.0)) / steps * 1e6 for k in long}


def serialization_us() -> dict:
    """rclpy serialize / deserialize [us] of one lockstep step's messages, no DDS involved.

    One step publishes /odom, /clock, /wheel_states, /perturbation, /reference,
    /tracking_error, /cmd_vel; they are delivered (deserialized) 1 + 4 (/clock: the
    reference node and three time sources), 2, 1, 1 times to the graph's nodes (the
    recorder takes raw CDR, no deserialization).
    """
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    js = JointState(name=['r', 'l'], position=[0.0, 0.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])
    step = [(Odometry(), 1), (Clock(), 4), (js, 0), (TwistStamped(), 0), (Odometry(), 2),
            (PoseStamped(), 1), (TwistStamped(), 1)]
    n = 2000
    ser = de = 0.0
    for msg, readers in step:
        t0 = time.perf_counter()
        for _ in range(n):
            data = serialize_message(msg)
        t1 = time.perf_counter()
        for _ in range(n):
            deserialize_message(data, type(msg))
        t2 = time.perf_counter()
        ser += (t1 - t0) / n
        de += (t2 - t1) / n * readers
    return {'serialize': ser * 1e6, 'deserialize': de * 1e6}


#: (bringup mode, DIFFBOT_EXECUTOR, DIFFBOT_DECODE): raw = the nodes' CDR views (default),
#: rclpy = rclpy's message objects (as before the views)
def idle_cpu_percent(root: Path, executor: str, seconds: float = 3.0) -> float:
    """CPU [%] of one node process (the controller, lockstep, no inputs) idling ``seconds``:
    does the executor busy-loop with nothing to do?"""
    import psutil

    from diffbot_interception.core.params import dump_config, load_config
    from diffbot_interception.testing.graph import start_node, wait_for_text
    params, log = root / f'idle_{executor}.yaml', root / f'idle_{executor}.log'
    dump_config(load_config(None), params)
    env = dict(os.environ, DIFFBOT_EXECUTOR=executor)
    with start_node('controller_node', 113, params, log=log, env=env) as proc:
        wait_for_text(log, 'parameters read', timeout=60)
        ps = psutil.Process(proc.pid)
        c0, t0 = sum(ps.cpu_times()[:2]), time.monotonic()
        time.sleep(seconds)
        return 100.0 * (sum(ps.cpu_times()[:2]) - c0) / (time.monotonic() - t0)


CONFIGS = (('composed', 'events', 'raw'), ('composed', 'events', 'rclpy'),
           ('composed', 'single', 'raw'), ('processes', 'events', 'raw'),
           ('processes', 'events', 'rclpy'), ('processes', 'single', 'raw'))


def measure(root: Path, say) -> dict:
    """{config: {'cpu': {process: us/step}, 'rate': steps/s, 'cats': {...}}}."""
    (root / 'site').mkdir(parents=True)
    (root / 'site' / 'sitecustomize.py').write_text(SITE)
    steps = round((LONG - SHORT) / 0.001)
    out = {}
    for config in CONFIGS:
        tag = '_'.join(config)
        runs = {d: one_run(root, f'{tag}_{d:g}', config, d, False) for d in (SHORT, LONG)}
        res = {'cpu': per_step(runs[LONG][0], runs[SHORT][0], steps),
               'rate': runs[LONG][2]['rate']}
        if config[1] == 'events':
            prof = {d: one_run(root, f'{tag}_{d:g}_prof', config, d, True)
                    for d in (SHORT, LONG)}
            res['cats'] = per_step(prof[LONG][1], prof[SHORT][1], steps)
            res['prof_rate'] = prof[LONG][2]['rate']
        out[config] = res
        say(f'  {tag}: {res["rate"]:.0f} steps/s; CPU per step [us] '
            + ', '.join(f'{k} {v:.0f}' for k, v in sorted(res['cpu'].items()))
            + ('' if 'cats' not in res else '; profile [us/step, under cProfile at '
               f'{res["prof_rate"]:.0f} steps/s] '
               + ', '.join(f'{k} {v:.0f}' for k, v in sorted(res['cats'].items(),
                                                            key=lambda kv: -kv[1]))))
    return out


def run(say=print) -> list[dict]:
    """Every run (~1-2 minutes); returns the figures (see the module docstring)."""
    root = Path(tempfile.mkdtemp(prefix='bench_profile_'))
    load0 = os.getloadavg()[0]
    res = measure(root, say)
    out = []
    for config, r in res.items():
        tag = 'graph.step.' + '.'.join(config)
        out.append(entry(f'{tag}.steps_per_s', r['rate'],
                         f'control steps/s at 1 kHz with the recorder (run of {LONG:g} s)'))
        for proc, us in sorted(r['cpu'].items()):
            out.append(entry(f'{tag}.cpu_us.{proc}', us, 'us CPU per step (all threads)'))
        wall = 1e6 / r['rate']
        out.append(entry(f'{tag}.cpu_over_wall', sum(r['cpu'].values()) / wall,
                         'CPU per step / wall per step (2 cores: at most 2)'))
        total = sum(r.get('cats', {}).values())
        for cat, us in sorted(r.get('cats', {}).items(), key=lambda kv: -kv[1]):
            out.append(entry(f'{tag}.profile.{cat}', 100.0 * us / total,
                             f'% of profiled time per step ({us:.0f} us under cProfile)'))
    for executor in ('events', 'single'):
        pct = idle_cpu_percent(root, executor)
        say(f'  idle controller process, {executor} executor: {pct:.1f} % CPU')
        out.append(entry(f'graph.idle_node_cpu_percent.{executor}', pct,
                         '% CPU of one idle node process (separate-process busy-loop check)'))
    ser = serialization_us()
    out.append(entry('graph.step.serialize_us', ser['serialize'],
                     'us per step: rclpy serialize of the 7 messages, no DDS'))
    out.append(entry('graph.step.deserialize_us', ser['deserialize'],
                     'us per step: rclpy deserialize of the 10 node deliveries, no DDS'))
    out.append(entry('machine.load_average_1min.bench_profile', load0, 'at start'))
    return out


if __name__ == '__main__':
    from run_all import format_table  # the one table of every benchmark
    print(format_table(run()))

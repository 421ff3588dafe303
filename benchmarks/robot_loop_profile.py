"""The profile of bench_robot_loop (``--profile``): where a node's callback spends its CPU.

Every process of a profiled run (bringup, the nodes, the outside driver) loads :data:`SITE`
as its ``sitecustomize`` (``PYTHONPATH``); bench_robot_loop's ``Window`` signals them once
the loop runs and again before its end, and :func:`profile_summary` prints, per process, the
CPU per call of the loop's callbacks.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

PROFILED = ('_on_odom', '_on_reference', '_on_error', '_on_timer', '_on_cmd', 'publish',
            'command', 'tracking_error_aim', 'control', 'limit_command', 'pose_twist', 'offer',
            'counted', 'apply', '_on_message', 'write', 'unicycle_arc', 'future_dated', 'now',
            'get_subscription_count', 'decode')


def profile_summary(prof_dir: Path, say) -> None:
    """Per process: CPU time per call [us] of the loop's callbacks, cumulative and own
    (cProfile on the main thread's CPU clock; it inflates Python calls several-fold, so
    read them as shares), and the process's CPU time (all its threads)."""
    import pstats
    for path in sorted(prof_dir.glob('*.prof')):
        stats = pstats.Stats(str(path)).stats
        cpu = json.loads(path.with_suffix('.json').read_text())['cpu']
        rows = []
        for (fname, line, func), (_, calls, tot, cum, _) in stats.items():
            ours = 'diffbot_interception/' in fname or 'robot_loop' in fname
            if func in PROFILED and (ours or '/rclpy/' in fname) and calls >= 50:
                short = fname.split('diffbot_interception/' if ours else 'site-packages/')[-1]
                rows.append((cum / calls * 1e6, f'{short}:{line} {func}', calls, tot / calls * 1e6))
        say(f'  profile {path.stem}: CPU {cpu:.2f} s')
        for per, where, calls, own in sorted(rows, reverse=True)[:14]:
            say(f'      {per:8.1f} us/call (own {own:6.1f})  x{calls:<6d} {where}')


#: every process of a profiled run loads this ``sitecustomize``: SIGUSR1 starts a cProfile of
#: its main thread on that thread's CPU clock (a shared machine preempts: wall time would
#: count the waits; and started late, the numba loading at start is left out, which the
#: profiler would slow twenty-fold), SIGUSR2 stops it and writes it with the process's CPU
SITE = '''
import json, os, signal, sys, time
_dir = os.environ.get('DIFFBOT_PROFILE_DIR')
if _dir:
    import cProfile
    _prof = cProfile.Profile(time.thread_time_ns, 1e-9)
    _cpu = [0.0]
    def _start(*_):
        _cpu[0] = time.process_time()
        _prof.enable()
    def _dump(*_):
        _prof.disable()
        name = next((a for a in sys.argv if 'diffbot_interception' in a), sys.argv[0])
        name = os.path.basename(name).removesuffix('.py').removesuffix('_node')
        stem = os.path.join(_dir, f'{name}.{os.getpid()}')
        with open(stem + '.json', 'w') as fh:
            json.dump({'name': name, 'cpu': time.process_time() - _cpu[0]}, fh)
        _prof.dump_stats(stem + '.prof')
    signal.signal(signal.SIGUSR1, _start)
    signal.signal(signal.SIGUSR2, _dump)
'''


def profiled_env(prof_dir: Path) -> dict:
    """The environment that makes every process of a run load :data:`SITE`."""
    site = prof_dir / 'site'
    site.mkdir(parents=True, exist_ok=True)
    (site / 'sitecustomize.py').write_text(SITE)
    path = os.pathsep.join(p for p in (str(site), os.environ.get('PYTHONPATH', '')) if p)
    return dict(os.environ, PYTHONPATH=path, DIFFBOT_PROFILE_DIR=str(prof_dir))

"""Per-call time of the Nav2 controllers (issue 24 item 3): RPP, Graceful, MPPI on one core.

Each controller is called from Python exactly as a node would call it once per control
period (Python floats, the (n, 3) path array, the packed parameters and the state arrays),
inside a closed loop with a plain unicycle so that every call sees a new pose; only the
call is timed (``time.perf_counter_ns``).  The process is pinned to one CPU and numba to
one thread.  Path: y = 0.5 sin(x / 1.5 m), x in [0, 20] m, poses at most 0.05 m apart.

Targets: RPP and Graceful p99 below 1000 us (a 1 kHz loop); MPPI with Nav2's defaults
(batch_size 1000, time_steps 56 x model_dt 0.05 s = 2.8 s) p99 below 20 ms (50 Hz).  Each
is given as wall-clock time and as the thread's CPU time per call: on a machine whose load
exceeds its cores the wall clock includes the time the process waited for a core.
Compile times are measured in fresh processes: cold (an empty ``NUMBA_CACHE_DIR``) and
loading from numba's cache.  The load average is printed: other sessions share the cores.

``run()`` returns ``[{"name", "value", "unit", "target", "meets"}, ...]``; as a script it
prints them as a table.  ``--quick`` makes fewer calls.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time

os.environ.setdefault('NUMBA_NUM_THREADS', '1')

import numpy as np  # noqa: E402

CALLS_FAST = 20000
CALLS_MPPI = 400
TARGET_FAST_US = 1000.0  # 1 kHz
TARGET_MPPI_US = 20000.0  # 50 Hz

_COMPILE = r'''
import json, time
t0 = time.perf_counter()
import numpy as np
from diffbot_interception.core.followers.path_follow import prepare_path
from diffbot_interception.core.followers import graceful, rpp
from diffbot_interception.core.followers.mppi import Mppi
from diffbot_interception.core.followers.mppi_params import pack_mppi
out = {'import': time.perf_counter() - t0}
P = prepare_path(np.array([[0.0, 0.0], [3.0, 0.0]]))
t = time.perf_counter(); rpp.rpp_step(0.0, 0.1, 0.0, 0.0, 0.0, 0.001, P, rpp.pack_rpp(), rpp.rpp_state())
out['rpp'] = time.perf_counter() - t
t = time.perf_counter()
graceful.graceful_step(0.0, 0.1, 0.0, 0.0, 0.0, P, graceful.pack_graceful(), graceful.graceful_state())
out['graceful'] = time.perf_counter() - t
m = Mppi(pack_mppi({'batch_size': 10}), 0)
t = time.perf_counter(); m.step(0.0, 0.1, 0.0, 0.0, 0.0, 0.02, P); out['mppi'] = time.perf_counter() - t
print(json.dumps(out))
'''


def wave_path():
    """y = 0.5 sin(x / 1.5) for x in [0, 20] m: curving all along, its goal far away (MPPI's
    goal critic takes over within 1.4 m of the goal, Euclidean, whatever the path between)."""
    from diffbot_interception.core.followers.path_follow import prepare_path
    x = np.linspace(0.0, 20.0, 400)
    return prepare_path(np.column_stack([x, 0.5 * np.sin(x / 1.5)]), 0.05)


def pin_one_core() -> str:
    """Pin this process to one CPU (the last allowed one); returns a description."""
    try:
        cpu = max(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        return f'cpu {cpu}'
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return 'not pinned'


def time_loop(call, n: int, dt: float) -> np.ndarray:
    """Per-call times [us] of ``call(x, y, th, v, w) -> (v, w, status)`` in a closed loop,
    (n, 2): wall clock and this thread's CPU time (the CPU time leaves out the waits of an
    overloaded machine).  Raises if a call stops following the path."""
    x, y, th, v, w = 0.0, 0.05, 0.3, 0.0, 0.0
    out = np.empty((n, 2))
    for k in range(n):
        t0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        v, w, status = call(x, y, th, v, w)
        out[k] = (time.perf_counter_ns() - t0) * 1e-3, (time.thread_time_ns() - c0) * 1e-3
        if status not in (0, 1):  # FOLLOWING, ROTATING
            raise RuntimeError(f'call {k} returned status {status} at ({x:.2f}, {y:.2f})')
        x, y, th = x + dt * v * math.cos(th), y + dt * v * math.sin(th), th + dt * w
    return out


def fast_controllers(n: int) -> dict:
    """{name: per-call times [us]} of RPP and Graceful at 1 kHz."""
    from diffbot_interception.core.followers import graceful, rpp
    path = wave_path()
    rp, gp = rpp.pack_rpp(), graceful.pack_graceful()
    out = {}
    for name, fn, st in (('rpp', lambda x, y, th, v, w, s: rpp.rpp_step(x, y, th, v, w, 1e-3, path, rp, s),
                          rpp.rpp_state),
                         ('graceful', lambda x, y, th, v, w, s: graceful.graceful_step(x, y, th, v, w, path, gp, s),
                          graceful.graceful_state)):
        s = st()
        fn(0.0, 0.0, 0.0, 0.0, 0.0, s)  # compile / load
        s = st()
        out[name] = time_loop(lambda x, y, th, v, w: fn(x, y, th, v, w, s), n, 1e-3)  # noqa: B023 (called within this iteration)
    return out


def mppi_times(n: int, overrides: dict) -> np.ndarray:
    """Per-call times [us] of MPPI at 50 Hz with ``overrides`` of Nav2's defaults."""
    from diffbot_interception.core.followers.mppi import Mppi
    from diffbot_interception.core.followers.mppi_params import pack_mppi
    path = wave_path()
    Mppi(pack_mppi({'batch_size': 10}), 0).step(0.0, 0.0, 0.0, 0.0, 0.0, 0.02, path)  # compile
    m = Mppi(pack_mppi(overrides), 1)
    return time_loop(lambda x, y, th, v, w: m.step(x, y, th, v, w, 0.02, path), n, 0.02)


def compile_times() -> dict:
    """First-call times [s] of each controller: cold cache, then loaded from the cache."""
    env = {**os.environ, 'NUMBA_NUM_THREADS': '1'}
    out = {}
    with tempfile.TemporaryDirectory(prefix='numba-cache-') as cache:
        for kind in ('cold', 'cached'):
            res = subprocess.run([sys.executable, '-c', _COMPILE], env={**env, 'NUMBA_CACHE_DIR': cache},
                                 capture_output=True, text=True, check=True, timeout=900)
            out[kind] = json.loads(res.stdout.strip().splitlines()[-1])
    return out


def entry(name, value, unit, target=None):
    """One figure; ``target`` is an upper bound here (a time), ``meets`` None without one."""
    meets = None if target is None else bool(value <= target)
    return {'name': name, 'value': float(value), 'unit': unit, 'target': target, 'meets': meets}


def _stats(prefix, us, target) -> list:
    wall, cpu = us[:, 0], us[:, 1]
    return [entry(f'{prefix}.median', np.median(wall), 'us per call'),
            entry(f'{prefix}.p99', np.percentile(wall, 99), 'us per call', target),
            entry(f'{prefix}.max', wall.max(), 'us per call'),
            entry(f'{prefix}.cpu.median', np.median(cpu), 'us CPU per call'),
            entry(f'{prefix}.cpu.p99', np.percentile(cpu, 99), 'us CPU per call', target)]


def run(quick: bool = False) -> list[dict]:
    load0 = os.getloadavg()
    where = pin_one_core()
    n_fast, n_mppi = (2000, 60) if quick else (CALLS_FAST, CALLS_MPPI)
    out = []
    for name, us in fast_controllers(n_fast).items():
        out += _stats(f'controllers.{name}.1kHz', us, TARGET_FAST_US)
    out += _stats('controllers.mppi.b1000_t56', mppi_times(n_mppi, {}), TARGET_MPPI_US)
    out += _stats('controllers.mppi.b1000_t56.regenerate_noises',
                  mppi_times(n_mppi, {'regenerate_noises': True}), TARGET_MPPI_US)
    out += _stats('controllers.mppi.b1000_t56.path_align',
                  mppi_times(n_mppi, {'PathAlignCritic.enabled': True}), TARGET_MPPI_US)
    out += _stats('controllers.mppi.b2000_t56', mppi_times(n_mppi, {'batch_size': 2000}), TARGET_MPPI_US)
    out += _stats('controllers.mppi.b1000_t56.lag_model',
                  mppi_times(n_mppi, {'model_tau_v': 0.05, 'model_tau_w': 0.05, 'model_delay': 0.05}),
                  TARGET_MPPI_US)
    comp = compile_times()
    for kind in ('cold', 'cached'):
        for name in ('rpp', 'graceful', 'mppi'):
            out.append(entry(f'controllers.{name}.compile.{kind}', comp[kind][name], 's'))
    import numba
    out += [entry('machine.threads', numba.get_num_threads(), f'numba threads, {where}'),
            entry('machine.load_average_1min', load0[0], 'runnable processes at start'),
            entry('machine.load_average_1min.end', os.getloadavg()[0], 'runnable processes at end')]
    return out


if __name__ == '__main__':
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from run_all import format_table  # the one table of every benchmark
    print(format_table(run(quick='--quick' in sys.argv)))

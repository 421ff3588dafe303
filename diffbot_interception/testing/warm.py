"""Compile the numba kernels once, before parallel test workers start (``make test``).

Every kernel compiles lazily into numba's on-disk cache (core/_jit.py), which is keyed by
the source file's path: a fresh clone starts cold.  A cold cache costs about a minute of
compiling on the first simulator test; under pytest-xdist each worker would pay it at
the same time and write the same cache.  `warm` compiles the batch simulator on numba's
thread pool and its one-thread variant (with the lag fit's error kernel) in two processes
at once, one per core, so the workers load them from the cache.  With a warm cache it only
loads them (a few seconds).  Run alone: ``python -m diffbot_interception.testing.warm``.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'paper_circle.yaml'
PARTS = ('pool', 'serial')
MODULE = 'diffbot_interception.testing.warm'


def compile_part(part: str) -> None:
    """Compile (or load) one part of the kernels in this process (see :data:`PARTS`)."""
    from diffbot_interception.core.params import load_config
    from diffbot_interception.core.simulate import batch_vectors, simulate_vectors
    from diffbot_interception.core.timebase import Timing
    cfg = load_config(CONFIG if CONFIG.exists() else None, {'scenario.duration': 0.05})
    vec, timing = batch_vectors(cfg, (), None), Timing.of(cfg.scenario)
    if part == 'pool':
        simulate_vectors(vec, timing, record=True)
        return
    simulate_vectors(vec, timing, record=True, threads=1)
    import numpy as np

    from diffbot_interception.identification import lagfit
    t = np.arange(50) * 0.01  # the lag fit's error on a tiny step response
    lagfit._Problem(t, (t > 0.1).astype(float), np.zeros_like(t), 0.0).sse(0.1, 0.02)


def warm() -> float:
    """Compile (or load) the kernels the tests use, both parts at once; the seconds it took."""
    t0 = time.monotonic()
    procs = [subprocess.Popen([sys.executable, '-m', MODULE, '--part', p]) for p in PARTS]
    codes = [p.wait() for p in procs]
    if any(codes):
        raise RuntimeError(f'compiling the numba kernels failed (exit codes {codes})')
    return time.monotonic() - t0


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ['--part'] and argv[1:2] and argv[1] in PARTS:
        compile_part(argv[1])
        return
    took = warm()
    load = ', '.join(f'{x:.2f}' for x in os.getloadavg())
    print(f'numba kernels ready in {took:.1f} s (load average {load})', flush=True)


if __name__ == '__main__':
    main()

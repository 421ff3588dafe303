"""Compile the numba kernels once, before parallel test workers start (``make test``).

Every kernel compiles lazily into numba's on-disk cache (core/_jit.py).  A cold cache costs
about a minute of compiling on the first simulator test; under pytest-xdist each worker
would pay it at the same time and write the same cache.  `warm` compiles the batch
simulator (numba's thread pool and the one-thread variant) and the lag fit's error kernel
in this process, so the workers load them from the cache.  With a warm cache it only loads
them (a few seconds).  Run alone: ``python -m diffbot_interception.testing.warm``.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'paper_circle.yaml'


def warm() -> float:
    """Compile (or load) the kernels the tests use; returns the seconds it took."""
    t0 = time.monotonic()
    import numpy as np

    from diffbot_interception.core.params import load_config
    from diffbot_interception.core.simulate import batch_vectors, simulate_vectors
    from diffbot_interception.core.timebase import Timing
    from diffbot_interception.identification import lagfit
    cfg = load_config(CONFIG if CONFIG.exists() else None, {'scenario.duration': 0.05})
    vec, timing = batch_vectors(cfg, (), None), Timing.of(cfg.scenario)
    simulate_vectors(vec, timing, record=True)
    simulate_vectors(vec, timing, record=True, threads=1)
    t = np.arange(50) * 0.01  # the lag fit's error on a tiny step response
    prob = lagfit._Problem(t, (t > 0.1).astype(float), np.zeros_like(t), 0.0)
    prob.sse(0.1, 0.02)
    return time.monotonic() - t0


def main() -> None:
    took = warm()
    load = ', '.join(f'{x:.2f}' for x in os.getloadavg())
    print(f'numba kernels ready in {took:.1f} s (load average {load})', flush=True)


if __name__ == '__main__':
    main()

"""The command pipeline of a batch whose runs have no envelope: the same numbers, less work.

With every bound of ``limits.*`` off (NaN) and the driver's static gains 1, what
:func:`.controllers.limit_command` does to the law's (v, w) reduces to a few operations:
the division by a gain of 1 is exact, :func:`.controllers._saturate` returns (v, w)
unchanged, and :func:`.controllers._rate` with a NaN bound returns ``prev + (value -
prev)``, which round-off may make differ from ``value`` in the last bit.
:func:`limit_command_as` with ``limited`` False performs exactly those operations, so
the batch simulator's loop (core.rollout), compiled for such a batch, gives the same
numbers as the nodes, which always call :func:`.controllers.limit_command`.  Measured
by ``benchmarks/bench_simulator.py``: the full envelope costs about a fifth of a base
step (issue 25 item 4).
"""
import math

import numpy as np

from diffbot_interception.core._jit import kernel
from diffbot_interception.core.controllers import GAIN_V, GAIN_W, KEEP_CURVATURE, N_LIMITS, limit_command

#: the slots of lp that are bounds (NaN = off); the rest are the gains and the saturation mode
BOUNDS = tuple(c for c in range(N_LIMITS) if c not in (KEEP_CURVATURE, GAIN_V, GAIN_W))


def any_limited(lp) -> bool:
    """True if some row of ``lp`` (n, N_LIMITS) has a bound on or a static gain other
    than 1, i.e. needs :func:`.controllers.limit_command` itself."""
    lp = np.atleast_2d(np.asarray(lp, dtype=np.float64))
    bounds_off = np.isnan(lp[:, list(BOUNDS)]).all()
    return not (bounds_off and (lp[:, GAIN_V] == 1.0).all() and (lp[:, GAIN_W] == 1.0).all())


@kernel
def limit_command_as(limited, v, w, v_prev, w_prev, dt, lp):
    """:func:`.controllers.limit_command`, or (``limited`` False: ``lp`` has no bound and
    gains 1, :func:`any_limited`) the operations it then performs, written out."""
    if limited:
        return limit_command(v, w, v_prev, w_prev, dt, lp)
    if not (math.isfinite(v) and math.isfinite(w)):
        return 0.0, 0.0, 1
    if dt > 0.0:
        v, w = v_prev + (v - v_prev), w_prev + (w - w_prev)
    return v, w, 0

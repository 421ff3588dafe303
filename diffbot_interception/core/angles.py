"""Angle wrapping, eqs. (19)-(20): the one function every block that forms an angle difference uses.

Its own module so that the path kernels (:mod:`.path`), the trajectories that dispatch to them
and the error transform (:mod:`.transform`, which re-exports it) import it without a cycle.
"""
import math

from diffbot_interception.core._jit import kernel


@kernel
def wrap_angle(a):
    """Angle a [rad] wrapped to [-pi, pi), eqs. (19)-(20)."""
    if -math.pi <= a < math.pi:
        return a
    w = a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))
    if w < -math.pi:  # a just below pi: a + pi rounded up to 2 pi
        w += 2.0 * math.pi
    elif w >= math.pi:
        w -= 2.0 * math.pi
    return w

"""One robot's path follower: the kernel of ``controller.name`` with its state (no ROS here).

:class:`Follower` dispatches to :func:`.rpp.rpp_step`, :func:`.graceful.graceful_step` or
:class:`.mppi.Mppi` and owns what they keep between calls (the index of the first pose not
passed, the goal checker's latches, MPPI's warm start and noise).  :meth:`Follower.set_path`
is Nav2's ``setPlan``: a new path resets that state.  GOAL_REACHED is latched until the next
path (Nav2's controller server ends the goal there: the kernels' goal checker alone would
wake again once the robot's heading drifts out of ``yaw_goal_tolerance``).  The controller node
(:mod:`diffbot_interception.nodes.follower`) calls it once per command.

MPPI is seeded with :data:`MPPI_SEED` unless told otherwise (the controller node and the
batch simulator give it ``sensing.seed``): its noise is drawn from that seed
on the first call and, after a new path, from where the generator stood (Nav2's ``reset``),
so a run is reproducible (a lockstep run with MPPI gives the same commands every time).
With ``mppi.model_tau_v``, ``mppi.model_tau_w`` or ``mppi.model_delay`` > 0 (the identified
velocity lag, e.g. from ``diffbot identify``) its rollouts use that model (:mod:`.mppi_rollout`).
"""
from __future__ import annotations

import numpy as np

from diffbot_interception.core.followers.path_follow import FOLLOWING, GOAL_REACHED, NO_VALID_CONTROL, ROTATING
from diffbot_interception.core.spec import FOLLOWERS

#: the seed of MPPI's noise generator in the controller node (fixed: runs are reproducible)
MPPI_SEED = 0
#: status names, as /diagnostics and the log say them
STATUS = {FOLLOWING: 'following', ROTATING: 'rotating', GOAL_REACHED: 'goal reached',
          NO_VALID_CONTROL: 'no valid control'}
#: a straight path the kernels are loaded (compiled) on before the first real call
_WARM_PATH = np.column_stack((np.linspace(0.0, 1.0, 21), np.zeros(21), np.zeros(21)))


class Follower:
    """Follower ``name`` (rpp | graceful | mppi) with packed parameters ``params``
    (:func:`.from_config.follower_params`); ``seed``: MPPI's (see the module docstring).
    The kernels are imported here, not with the module: numba only for a follower used."""

    def __init__(self, name: str, params, seed: int = MPPI_SEED):
        if name not in FOLLOWERS:
            raise ValueError(f'controller.name={name!r} is not a path follower; followers: '
                             f'{", ".join(FOLLOWERS)}')
        self.name, self.params, self.seed = name, np.ascontiguousarray(params, dtype=np.float64), seed
        self.path = self.state = None
        self.arrived = False  # GOAL_REACHED latched until the next path
        if name == 'rpp':
            from diffbot_interception.core.followers.rpp import rpp_state, rpp_step
            self._fresh, self._kernel = rpp_state, rpp_step
        elif name == 'graceful':
            from diffbot_interception.core.followers.graceful import graceful_state, graceful_step
            self._fresh = graceful_state
            self._kernel = lambda x, y, th, v, w, dt, path, gp, st: graceful_step(x, y, th, v, w, path, gp, st)
        else:
            from diffbot_interception.core.followers.mppi import Mppi
            self.mppi = Mppi(self.params, seed)
            self._fresh = None
            self._kernel = lambda x, y, th, v, w, dt, path, mp, st: self.mppi.step(x, y, th, v, w, dt, path)

    def load(self) -> None:
        """Compile (or load) the kernel now, on a throwaway follower, not on the first command."""
        warm = Follower(self.name, self.params, self.seed)
        warm.set_path(_WARM_PATH)
        warm.step(0.0, 0.0, 0.0, 0.0, 0.0, 0.02)

    def set_path(self, path) -> None:
        """Follow ``path`` (n, 3) [m, m, rad] from now on, from a fresh state (Nav2's setPlan)."""
        path = np.ascontiguousarray(path, dtype=np.float64)
        if path.ndim != 2 or path.shape[0] < 1 or path.shape[1] != 3:
            raise ValueError(f'a follower path must be (n, 3) with n >= 1, got {path.shape}')
        self.path, self.arrived = path, False
        if self._fresh is not None:
            self.state = self._fresh()
        else:
            self.mppi.reset()

    def step(self, x, y, th, v, w, dt) -> tuple:
        """(v_c [m/s], w_c [rad/s], status) for the pose (x [m], y [m], th [rad]), the
        measured (v [m/s], w [rad/s]) and dt [s] since the last command (RPP's rotation
        acceleration limit, MPPI's control period; Graceful does not use it)."""
        if self.path is None:
            raise ValueError('a follower needs a path first (set_path)')
        if self.arrived:
            return 0.0, 0.0, GOAL_REACHED
        v_c, w_c, status = self._kernel(float(x), float(y), float(th), float(v), float(w), float(dt),
                                        self.path, self.params, self.state)
        self.arrived = status == GOAL_REACHED
        return float(v_c), float(w_c), int(status)

"""The packed vectors of a batch: every parameter the simulator reads, one row per run.

:func:`config_vectors` packs one config (each block's own ``pack_*``); :func:`batch_vectors`
tiles it over n runs and sets registered tunables by column.  A study stacks the rows of
many configs instead (any parameter of the table can then vary per run).
"""
from __future__ import annotations

import numpy as np

from diffbot_interception.core.controllers import CODE, pack_controller, pack_limits
from diffbot_interception.core.driver import pack_driver
from diffbot_interception.core.dynamics import pack_dynamics, pack_perturbation, pack_robot
from diffbot_interception.core.metrics import pack_metrics
from diffbot_interception.core.reference import build_reference, offline_anchor
from diffbot_interception.core.spec import CONTROLLERS, FOLLOWERS, TRACKING_LAWS
from diffbot_interception.core.time_scaling import SP_LAG_SLOW, pack_time_scaling
from diffbot_interception.core.transform import pack_strategy
from diffbot_interception.core.tunables import tunable

#: the packed vectors of a batch, each (n, k): one row per run (TP, the trajectory, is one)
VECTORS = ('S0', 'SP', 'CP', 'LP', 'RPN', 'RPT', 'DP', 'QP', 'PP', 'MP')

#: the batch vector holding each registry vector name (FP: a path follower's parameters,
#: core.followers.from_config; present only when ``controller.name`` is a follower)
VECTOR_OF = {'cp': 'CP', 'sp': 'SP', 'dp': 'DP', 'fp': 'FP'}


def _controller_vectors(cfg) -> dict:
    """CP (and FP for a path follower: its own vector; CP then only carries its code)."""
    name = cfg.controller.name
    if name not in FOLLOWERS:
        return {'CP': pack_controller(cfg)}
    from diffbot_interception.core.followers.from_config import follower_params
    cp = pack_controller(cfg.replace(**{'controller.name': TRACKING_LAWS[0]}))
    cp[CODE] = CONTROLLERS.index(name)
    return {'CP': cp, 'FP': follower_params(cfg)}


def config_vectors(cfg) -> dict:
    """Every packed vector of one config, ``{name: (k,)}`` (see :data:`VECTORS`), and TP
    (:func:`.reference.build_reference`: a path from ``path.file``, anchored as configured).
    SP is the strategy's vector and the reference's time scaling (core.time_scaling)."""
    sc = cfg.scenario
    sp = pack_strategy(cfg.strategy)
    assert sp.shape[0] == SP_LAG_SLOW  # the reference's time scaling follows (core.time_scaling)
    return dict(S0=np.array([sc.x0, sc.y0, sc.theta0, 0.0, 0.0, 0.0, 0.0]),
                TP=build_reference(cfg, anchor_pose=offline_anchor(cfg)).tp,
                SP=np.concatenate((sp, pack_time_scaling(sc))),
                **_controller_vectors(cfg),
                LP=pack_limits(cfg.limits), RPN=pack_robot(cfg.robot),
                RPT=pack_robot(cfg.robot, cfg.plant.mass_scale, cfg.plant.inertia_scale),
                DP=pack_dynamics(cfg.dynamics), QP=pack_perturbation(cfg.perturbation),
                PP=pack_driver(cfg.plant, cfg.sensing, sc.dt_plant), MP=pack_metrics(cfg))


def batch_vectors(cfg, names=(), X=None) -> dict:
    """Packed vectors, one row per run; column j of X (n, len(names)) sets tunable names[j].

    Raises ValueError for an unknown name or a finite value outside the range of the
    config key it stands for under ``cfg``'s strategy and controller.
    """
    one = config_vectors(cfg)
    X = np.zeros((1, 0)) if X is None else np.atleast_2d(np.asarray(X, dtype=np.float64))
    n = X.shape[0]
    out = {'TP': one['TP']}
    out.update({k: np.tile(one[k], (n, 1)) for k in VECTORS + (('FP',) if 'FP' in one else ())})
    for j, name in enumerate(names):
        t = tunable(name)
        _check_column(t, X[:, j], cfg.strategy.name, cfg.controller.name)
        out[VECTOR_OF[t.vector]][:, t.slot] = X[:, j]
    return out


def _check_column(t, column, strategy, controller) -> None:
    """Finite values of a tunable must lie in its spec range (non-finite rows cost +inf)."""
    spec = t.spec(strategy, controller) if controller in t.keys else None
    finite = column[np.isfinite(column)]
    if spec is None or not finite.size:
        return
    if finite.min() < spec.lo or finite.max() > spec.hi:
        raise ValueError(f'tunable parameter {t.name!r} out of range: allowed '
                         f'[{spec.lo:g}, {spec.hi:g}] (as {spec.name}), got {finite.min():g}..{finite.max():g}')

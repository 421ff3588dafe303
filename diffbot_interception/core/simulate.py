"""Batch simulator of the closed loop of Figure 2: n parameter sets of one scenario at once.

The loop calls the core's scalar kernels (trajectory, error transform, control law,
command limits, dynamic controller, plant) in the order the ROS graph does in
lockstep mode, so the graph reproduces these arrays to round-off.

Shapes (n runs, N = duration / dt_control control steps, samples at t_0..t_N):
``t`` (N+1,), ``ref`` (N+1, 5) = (x_r, y_r, theta_r, v_r, w_r), ``state`` (n, N+1, 5) =
(x, y, theta, v, w), ``err`` (n, N+1, 3) = (x_e, y_e, theta_e), ``theta_e_pose``
(n, N+1), ``cmd`` (n, N+1, 2) = (v_c, w_c), ``torque`` (n, N+1, 2) = (tau_R, tau_L),
``perturb`` (n, N+1, 2) = (dv, dw), ``run_ref`` (n, N+1, 5) = the reference each run
tracked (``ref`` unless its time is scaled), ``odom`` (n, N+1, 5) = the odometry the loop saw
(noisy, held: core.driver), ``energy`` (n, N+1, 4) = interval k's integrals of tau^2 dt
(R, L) and |tau omega| dt (R, L).  The state is the true one.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from diffbot_interception.core._jit import numba
from diffbot_interception.core.controllers import CODE
from diffbot_interception.core.driver import history_length
from diffbot_interception.core.metrics import (
    M_PROGRESS,
    N_STATS,
    S_DIVERGED,
    S_GUARDS,
    S_J_OWN,
    S_J_POSE,
    S_N_VALID,
    S_NONFINITE,
    init_stats,
    stats_metrics,
)
from diffbot_interception.core.packing import VECTOR_OF, VECTORS, batch_vectors, config_vectors  # noqa: F401
from diffbot_interception.core.path_cost import reference_path, stats_path
from diffbot_interception.core.rollout import DIVERGED, NS, run_batch, variant_of  # noqa: F401 (re-export)
from diffbot_interception.core.timebase import Timing, seconds
from diffbot_interception.core.trajectories import reference_state
from diffbot_interception.core.tunables import tunable

#: the per-run statistics of the rollout, stats[i, ...] (all slots: core.metrics.S_*)
J_OWN, J_POSE, GUARDS, NONFINITE, DIVERGED_FLAG, N_VALID = (S_J_OWN, S_J_POSE, S_GUARDS,
                                                            S_NONFINITE, S_DIVERGED, S_N_VALID)


def _reference_table(tp, n_steps, dtc_ns, out):
    """out[k] = reference (x_r, y_r, theta_r, v_r, w_r) at t_k: the same for every run."""
    for k in range(n_steps + 1):
        ref = reference_state(tp, (k * dtc_ns) * 1e-9)
        for c in range(5):
            out[k, c] = ref[c]


if numba is not None:
    _reference_table = numba.njit(cache=True, nogil=True)(_reference_table)


@dataclass(frozen=True)
class SimResult:
    """Arrays of a batch run (shapes in the module docstring) and per-run statistics.

    ``n_valid`` (n,): samples recorded per run (a diverged run stops early; its arrays
    are zero after that); ``names`` and ``X`` (n, len(names)): the tunables varied per
    run; ``vectors``: every packed vector of the runs, ``{name: (n, k)}`` (see
    :data:`VECTORS`), i.e. the values the simulator really used; ``stats`` (n, N_STATS):
    the in-loop measures (core.metrics.S_*), read with :meth:`metrics`.
    """

    t: np.ndarray
    ref: np.ndarray
    state: np.ndarray
    odom: np.ndarray
    err: np.ndarray
    theta_e_pose: np.ndarray
    cmd: np.ndarray
    torque: np.ndarray
    perturb: np.ndarray
    energy: np.ndarray
    J_own: np.ndarray
    J_pose: np.ndarray
    guard_activations: np.ndarray
    nonfinite: np.ndarray
    diverged: np.ndarray
    n_valid: np.ndarray
    names: tuple
    X: np.ndarray
    vectors: dict
    stats: np.ndarray
    dtc_ns: int
    measures: str = 'all'
    #: (n, N+1, 5) recorded: the reference each run tracked (its own under time scaling)
    run_ref: np.ndarray | None = None
    path: np.ndarray = None  #: the reference's path (core.path_cost); None in a cost batch without path measures
    path_s: np.ndarray = None

    def reference(self, i: int = 0) -> np.ndarray:
        """The reference (N+1, 5) run ``i`` tracked: ``ref``, or under time scaling
        (``scenario.lag_slow`` > 0, core.time_scaling) its own, p_r(tau_k) with the twist
        times the rate."""
        if self.run_ref is None or self.run_ref.shape[1] != self.ref.shape[0]:
            return self.ref
        return self.run_ref[i]

    @property
    def J_path(self) -> np.ndarray:
        """J_path (core.path_cost) per run from the in-loop sums, shape (n,); NaN where the
        loop did not accumulate them (a tracking law's batch without ``path=True``)."""
        w = self.vectors['MP'][:, M_PROGRESS]
        if self.path_s is None:  # laid out only for a batch with path measures or a record
            return np.full(self.stats.shape[0], np.nan)
        return np.array([stats_path(self.stats[i], float(self.path_s[-1]), w[i])[0]
                         for i in range(self.stats.shape[0])])

    def value(self, name: str, i: int = 0) -> float:
        """The value tunable ``name`` had in run ``i`` (from the packed vectors)."""
        t = tunable(name)
        return float(self.vectors[VECTOR_OF[t.vector]][i, t.slot])

    def metrics(self, i: int, cfg) -> dict:
        """Run ``i``'s metrics.json entry from the in-loop stats (``cfg``: its labels)."""
        if self.measures != 'all':
            raise ValueError(f"metrics() needs a batch run with measures='all', not {self.measures!r}")
        return stats_metrics(self.stats[i], cfg, self.dtc_ns)


def batch_arguments(vec, timing, record, path=True) -> tuple:
    """The arguments of :func:`.rollout.run_batch` for packed vectors ``vec`` under
    ``timing``: fresh state, history, record and stats arrays, and the reference table;
    ``path`` False: a one-point stand-in for the reference's path (a loop that reads no
    path, as a cost batch: laying it out takes longer than a short run)."""
    n = vec['CP'].shape[0]
    n_steps, n_sub, dtc, dtp = timing.n_steps, timing.n_sub, timing.dtc_ns, timing.dtp_ns
    m = n_steps + 1 if record else 1
    R = (np.zeros((n, m, 5)), np.zeros((n, m, 5)), np.zeros((n, m, 3)), np.zeros((n, m)),
         np.zeros((n, m, 2)), np.zeros((n, m, 2)), np.zeros((n, m, 2)), np.zeros((n, m, 4)),
         np.zeros((n, m, 5)))
    stats = np.zeros((n, N_STATS))
    init_stats(stats)
    S = np.zeros((n, NS))
    S[:, :7] = vec['S0']
    H = np.zeros((n, history_length(vec['PP'], n_sub), 2))
    ref = np.zeros((n_steps + 1, 5))
    _reference_table(vec['TP'], n_steps, dtc, ref)
    V = tuple(np.ascontiguousarray(vec[k], dtype=np.float64) for k in VECTORS[1:])
    path, s = reference_path(ref) if path else (np.zeros((1, 3)), np.zeros(1))
    return S, H, vec['TP'], ref, V, n_steps, n_sub, dtc, dtp, bool(record), R, stats, path, s


def _run(vec, args, record, measures, path, threads, timing) -> None:
    """The loop of the batch: a path follower's (core.follow_rollout, when ``vec`` has FP;
    its path laid out from the plan as the controller node does, core.followers.plan_path)
    or the tracking laws' (core.rollout)."""
    if 'FP' in vec:
        from diffbot_interception.core.follow_rollout import follow_variant_of, follower_arrays, run_follow_batch
        from diffbot_interception.core.followers.plan_path import plan_path
        fpath = plan_path(vec['TP'], seconds(timing.end_ns))
        F = follower_arrays(int(vec['CP'][0, CODE]), vec['FP'], vec['PP'], args[12], args[13], fpath)
        run_follow_batch(follow_variant_of(vec), args[:12], F, threads)
    else:
        run_batch(variant_of(vec, record, measures, path), args, threads)


def simulate_vectors(vec, timing, record=True, names=(), X=None, threads=None,
                     measures='all', path=False) -> SimResult:
    """Run the closed loop for each row of the packed vectors ``vec`` ({name: (n, k)} for
    :data:`VECTORS`, one ``TP`` (k,)) under one :class:`~.timebase.Timing`.

    ``threads=1`` runs on the calling thread and releases the GIL (so that several
    threads can simulate at once); otherwise ``threads`` (default numba's thread count)
    threads split the rows.  ``measures='cost'`` accumulates only what a cost needs (J,
    guards, non-finite commands, divergence; no energy, peaks or T_c: :meth:`SimResult.metrics`
    then refuses); the loop is compiled for what the batch uses (:mod:`.rollout`).
    ``path``: accumulate J_path (:mod:`.path_cost`) in the loop too (a path follower's loop
    always does).
    """
    with_path = bool(record or path or 'FP' in vec)
    args = batch_arguments(vec, timing, record, with_path)
    if threads is None:
        threads = numba.get_num_threads() if numba is not None else 1
    _run(vec, args, record, measures, path, threads, timing)
    ref, R, stats, dtc, m = args[3], args[10], args[11], timing.dtc_ns, args[10][0].shape[1]
    t = np.arange(m) * dtc * 1e-9  # = timing.step_time(k), vectorised
    # a row with a non-finite parameter is no controller at all: it costs +inf
    bad_row = ~np.isfinite(vec['CP']).all(axis=1) | ~np.isfinite(vec['SP']).all(axis=1)
    if 'FP' in vec:
        bad_row |= ~np.isfinite(vec['FP']).all(axis=1)
    n = vec['CP'].shape[0]
    X = np.zeros((n, 0)) if X is None else np.atleast_2d(np.asarray(X, dtype=np.float64))
    state, odom, err, thp, cmd, torque, pert, energy, refs = R
    return SimResult(t, ref if record else ref[:1], state, odom, err, thp, cmd, torque, pert,
                     energy, stats[:, J_OWN], stats[:, J_POSE], stats[:, GUARDS].astype(int),
                     stats[:, NONFINITE].astype(int), (stats[:, DIVERGED_FLAG] > 0) | bad_row,
                     n_valid=stats[:, N_VALID].astype(int), names=tuple(names), X=X,
                     vectors=vec, stats=stats, dtc_ns=dtc, measures=measures, run_ref=refs,
                     path=args[12] if with_path else None, path_s=args[13] if with_path else None)


def simulate(cfg, names=(), X=None, record=True) -> SimResult:
    """Run the closed loop for each row of X (default: one run of ``cfg`` as it is)."""
    vec = batch_vectors(cfg, names, X)
    return simulate_vectors(vec, Timing.of(cfg.scenario), record, names, X)


def cost(cfg, names, X, variant='own') -> np.ndarray:
    """The cost of each row of X, shape (n,); +inf where a run diverged. For PSO.

    ``variant``: 'own' / 'pose' J_ITSE (27) with the strategy's / the pose's heading error,
    'path' J_path (:mod:`.path_cost`).
    """
    if variant not in ('own', 'pose', 'path'):
        raise ValueError(f"cost variant must be 'own', 'pose' or 'path', got {variant!r}")
    vec = batch_vectors(cfg, names, X)
    res = simulate_vectors(vec, Timing.of(cfg.scenario), False, names, X, measures='cost',
                           path=variant == 'path')
    J = {'own': res.J_own, 'pose': res.J_pose}[variant] if variant != 'path' else res.J_path
    return np.where(res.diverged | ~np.isfinite(J), np.inf, J)

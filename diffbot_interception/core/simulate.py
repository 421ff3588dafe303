"""Batch simulator of the closed loop of Figure 2: n parameter sets of one scenario at once.

The loop calls the core's scalar kernels (trajectory, error transform, control law,
command limits, dynamic controller, plant) in the order the ROS graph does in
lockstep mode, so the graph reproduces these arrays to round-off.

Shapes (n runs, N = duration / dt_control control steps, samples at t_0..t_N):
``t`` (N+1,), ``ref`` (N+1, 5) = (x_r, y_r, theta_r, v_r, w_r), ``state`` (n, N+1, 5) =
(x, y, theta, v, w), ``err`` (n, N+1, 3) = (x_e, y_e, theta_e), ``theta_e_pose``
(n, N+1), ``cmd`` (n, N+1, 2) = (v_c, w_c), ``torque`` (n, N+1, 2) = (tau_R, tau_L),
``perturb`` (n, N+1, 2) = (dv, dw).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._jit import JIT_OPTIONS, numba
from .controllers import control, limit_command, pack_controller, pack_limits
from .dynamics import pack_dynamics, pack_perturbation, pack_robot, plant_interval
from .metrics import itse_term
from .timebase import Timing
from .reference import build_reference, offline_anchor
from .trajectories import reference_state
from .transform import pack_strategy, tracking_error
from .tunables import tunable

DIVERGED = 1e6  # |error| [m, rad] beyond which a run is stopped and costs +inf
#: the per-run statistics of the rollout, stats[i, ...]
J_OWN, J_POSE, GUARDS, NONFINITE, DIVERGED_FLAG, N_VALID = range(6)
#: the packed vectors of a batch, each (n, k): one row per run
VECTORS = ('S0', 'SP', 'CP', 'LP', 'RPN', 'RPT', 'DP', 'QP')


def _reference_table(tp, n_steps, dtc_ns, out):
    """out[k] = reference (x_r, y_r, theta_r, v_r, w_r) at t_k: the same for every run."""
    for k in range(n_steps + 1):
        ref = reference_state(tp, (k * dtc_ns) * 1e-9)
        for c in range(5):
            out[k, c] = ref[c]


def _rollout(lo, hi, S, tp, ref, SP, CP, LP, RPN, RPT, DP, QP, n_steps, n_sub, dtc_ns,
             dtp_ns, rec, state, err, thp, cmd, torque, pert, stats):
    """Simulate runs lo..hi-1; stats[i] = (J_own, J_pose, guard count, non-finite count,
    diverged, valid samples) at the slots J_OWN..N_VALID.

    Step-major (for each control step, every run of the chunk) so that what depends on the
    step only (the reference row and its sin/cos) is computed once per step; each run's
    plant state and previous command live in S[i] = (x, y, theta, v, w, phi_R, phi_L, v_c, w_c)
    between steps, as locals within one, so that the compiler reuses the error transform's
    sin/cos(theta) in the inlined :func:`plant_interval`.
    No refcounting (``_nrt=False``): the loop only reads and writes caller arrays.
    """
    dt_c = dtc_ns * 1e-9
    for k in range(n_steps + 1):
        t = (k * dtc_ns) * 1e-9
        x_r, y_r, th_r, v_r, w_r = ref[k, 0], ref[k, 1], ref[k, 2], ref[k, 3], ref[k, 4]
        for i in range(lo, hi):
            if stats[i, DIVERGED_FLAG] != 0.0:
                continue
            sp, cp, lp, dp = SP[i], CP[i], LP[i], DP[i]
            x, y, th, v, w, p_r, p_l, v_prev, w_prev = (S[i, 0], S[i, 1], S[i, 2], S[i, 3], S[i, 4],
                                                      S[i, 5], S[i, 6], S[i, 7], S[i, 8])
            x_e, y_e, th_e, th_p = tracking_error(sp, tp, t, x, y, th, x_r, y_r, th_r, v_r)
            v_c, w_c, g = control(t, x_e, y_e, th_e, v_r, w_r, cp)
            v_c, w_c, nf = limit_command(v_c, w_c, v_prev, w_prev, dt_c, lp)
            stats[i, N_VALID] = k + 1
            if k < n_steps:
                stats[i, GUARDS] += g
                stats[i, NONFINITE] += nf
                stats[i, J_OWN] += itse_term(t, x_e, y_e, th_e, dt_c)
                stats[i, J_POSE] += itse_term(t, x_e, y_e, th_p, dt_c)
            if rec:
                state[i, k, 0], state[i, k, 1], state[i, k, 2] = x, y, th
                state[i, k, 3], state[i, k, 4] = v, w
                err[i, k, 0], err[i, k, 1], err[i, k, 2], thp[i, k] = x_e, y_e, th_e, th_p
                cmd[i, k, 0], cmd[i, k, 1] = v_c, w_c
            if k < n_steps:
                x, y, th, v, w, p_r, p_l, tau_r, tau_l, dv_p, dw_p = plant_interval(
                    x, y, th, v, w, p_r, p_l, v_c, w_c, k * dtc_ns, n_sub, dtp_ns,
                    RPN[i], RPT[i], dp, QP[i])
                if rec:
                    torque[i, k, 0], torque[i, k, 1] = tau_r, tau_l
                    pert[i, k, 0], pert[i, k, 1] = dv_p, dw_p
            S[i, 0], S[i, 1], S[i, 2], S[i, 3], S[i, 4], S[i, 5], S[i, 6], S[i, 7], S[i, 8] = (
                x, y, th, v, w, p_r, p_l, v_c, w_c)
            if not (abs(x_e) < DIVERGED and abs(y_e) < DIVERGED and math.isfinite(th)):
                stats[i, DIVERGED_FLAG] = 1.0


if numba is not None:
    _reference_table = numba.njit(cache=True, nogil=True)(_reference_table)
    _rollout = numba.njit(_nrt=False, **JIT_OPTIONS)(_rollout)
    _prange = numba.prange
    _jit_par = numba.njit(cache=True, parallel=True)
else:  # pragma: no cover
    _prange = range

    def _jit_par(fn):
        return fn


@_jit_par
def _batch(S0, TP, REF, SP, CP, LP, RPN, RPT, DP, QP, n_steps, n_sub, dtc_ns, dtp_ns,
           rec, state, err, thp, cmd, torque, pert, stats, n_chunks=1):
    """All runs, split into n_chunks contiguous chunks of rows, one per thread (prange)."""
    n = CP.shape[0]
    S = np.zeros((n, 9))
    for i in range(n):
        for c in range(7):
            S[i, c] = S0[i, c]
    stats[:, :] = 0.0
    m = max(1, min(n_chunks, n))
    for c in _prange(m):
        _rollout(c * n // m, (c + 1) * n // m, S, TP, REF, SP, CP, LP, RPN, RPT, DP, QP, n_steps,
                 n_sub, dtc_ns, dtp_ns, rec, state, err, thp, cmd, torque, pert, stats)


@dataclass(frozen=True)
class SimResult:
    """Arrays of a batch run (shapes in the module docstring) and per-run statistics.

    ``n_valid`` (n,): samples recorded per run (a diverged run stops early; its arrays
    are zero after that); ``names`` and ``X`` (n, len(names)): the tunables varied per
    run; ``vectors``: every packed vector of the runs, ``{name: (n, k)}`` (see
    :data:`VECTORS`), i.e. the values the simulator really used.
    """

    t: np.ndarray
    ref: np.ndarray
    state: np.ndarray
    err: np.ndarray
    theta_e_pose: np.ndarray
    cmd: np.ndarray
    torque: np.ndarray
    perturb: np.ndarray
    J_own: np.ndarray
    J_pose: np.ndarray
    guard_activations: np.ndarray
    nonfinite: np.ndarray
    diverged: np.ndarray
    n_valid: np.ndarray
    names: tuple
    X: np.ndarray
    vectors: dict

    def value(self, name: str, i: int = 0) -> float:
        """The value tunable ``name`` had in run ``i`` (from the packed vectors)."""
        t = tunable(name)
        return float(self.vectors[VECTOR_OF[t.vector]][i, t.slot])


#: the batch vector holding each registry vector name
VECTOR_OF = {'cp': 'CP', 'sp': 'SP', 'dp': 'DP'}


def config_vectors(cfg) -> dict:
    """Every packed vector of one config, ``{name: (k,)}`` (see :data:`VECTORS`), and TP
    (:func:`.reference.build_reference`: a path from ``path.file``, anchored as configured)."""
    sc = cfg.scenario
    return dict(S0=np.array([sc.x0, sc.y0, sc.theta0, 0.0, 0.0, 0.0, 0.0]),
                TP=build_reference(cfg, anchor_pose=offline_anchor(cfg)).tp, SP=pack_strategy(cfg.strategy), CP=pack_controller(cfg),
                LP=pack_limits(cfg.limits), RPN=pack_robot(cfg.robot),
                RPT=pack_robot(cfg.robot, cfg.plant.mass_scale, cfg.plant.inertia_scale),
                DP=pack_dynamics(cfg.dynamics), QP=pack_perturbation(cfg.perturbation))


def batch_vectors(cfg, names=(), X=None) -> dict:
    """Packed vectors, one row per run; column j of X (n, len(names)) sets tunable names[j].

    Raises ValueError for an unknown name or a finite value outside the range of the
    config key it stands for under ``cfg``'s strategy and controller.
    """
    one = config_vectors(cfg)
    X = np.zeros((1, 0)) if X is None else np.atleast_2d(np.asarray(X, dtype=np.float64))
    n = X.shape[0]
    out = {'TP': one['TP']}
    out.update({k: np.tile(one[k], (n, 1)) for k in VECTORS})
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


def simulate(cfg, names=(), X=None, record=True) -> SimResult:
    """Run the closed loop for each row of X (default: one run of ``cfg`` as it is)."""
    vec = batch_vectors(cfg, names, X)
    n = vec['CP'].shape[0]
    timing = Timing.of(cfg.scenario)
    n_steps, n_sub, dtc, dtp = timing.n_steps, timing.n_sub, timing.dtc_ns, timing.dtp_ns
    m = n_steps + 1 if record else 1
    state, err = np.zeros((n, m, 5)), np.zeros((n, m, 3))
    thp, cmd = np.zeros((n, m)), np.zeros((n, m, 2))
    torque, pert, stats = np.zeros((n, m, 2)), np.zeros((n, m, 2)), np.zeros((n, 6))
    ref = np.zeros((n_steps + 1, 5))
    _reference_table(vec['TP'], n_steps, dtc, ref)
    threads = numba.get_num_threads() if numba is not None else 1
    _batch(vec['S0'], vec['TP'], ref, vec['SP'], vec['CP'], vec['LP'], vec['RPN'], vec['RPT'],
           vec['DP'], vec['QP'], n_steps, n_sub, dtc, dtp, record,
           state, err, thp, cmd, torque, pert, stats, threads)
    t = np.arange(m) * dtc * 1e-9  # = timing.step_time(k), vectorised
    # a row with a non-finite parameter is no controller at all: it costs +inf
    bad_row = ~np.isfinite(vec['CP']).all(axis=1) | ~np.isfinite(vec['SP']).all(axis=1)
    X = np.zeros((n, 0)) if X is None else np.atleast_2d(np.asarray(X, dtype=np.float64))
    return SimResult(t, ref if record else ref[:1], state, err, thp, cmd, torque, pert,
                     stats[:, J_OWN], stats[:, J_POSE], stats[:, GUARDS].astype(int),
                     stats[:, NONFINITE].astype(int), (stats[:, DIVERGED_FLAG] > 0) | bad_row,
                     n_valid=stats[:, N_VALID].astype(int), names=tuple(names), X=X,
                     vectors=vec)


def cost(cfg, names, X, variant='own') -> np.ndarray:
    """J_ITSE (27) for each row of X, shape (n,); +inf where a run diverged. For PSO."""
    res = simulate(cfg, names, X, record=False)
    J = res.J_own if variant == 'own' else res.J_pose
    return np.where(res.diverged | ~np.isfinite(J), np.inf, J)

"""Batch simulator of the closed loop of Figure 2: n parameter sets of one scenario at once.

The loop calls the core's scalar kernels (trajectory, error transform, control law,
command limits, dynamic controller, plant) in the order the ROS graph does in
lockstep mode, so the graph reproduces these arrays to round-off.

Shapes (n runs, N = duration / dt_control control steps, samples at t_0..t_N):
``t`` (N+1,), ``ref`` (N+1, 5) = (x_r, y_r, theta_r, v_r, w_r), ``state`` (n, N+1, 5) =
(x, y, theta, v, w), ``err`` (n, N+1, 3) = (x_e, y_e, theta_e), ``theta_e_pose``
(n, N+1), ``cmd`` (n, N+1, 2) = (v_c, w_c), ``torque`` (n, N+1, 2) = (tau_R, tau_L),
``perturb`` (n, N+1, 2) = (dv, dw), ``odom`` (n, N+1, 5) = the odometry the loop saw
(noisy, held: core.driver), ``energy`` (n, N+1, 4) = interval k's integrals of tau^2 dt
(R, L) and |tau omega| dt (R, L).  The state is the true one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from diffbot_interception.core._jit import JIT_OPTIONS, numba
from diffbot_interception.core.controllers import control, limit_command
from diffbot_interception.core.driver import (P_CONTROL_DELAY, P_DELAY, P_ODOM_EVERY, drive_interval, history_length,
                     ideal_sensing, odometry)
from diffbot_interception.core.metrics import (N_STATS, S_DIVERGED, S_E1_L, S_E1_R, S_E2_L, S_E2_R, S_GUARDS, S_J_OWN,
                      S_J_POSE, S_N_VALID, S_NONFINITE, accumulate, init_stats, stats_metrics)
from diffbot_interception.core.packing import VECTOR_OF, VECTORS, batch_vectors, config_vectors  # noqa: F401 (re-export)
from diffbot_interception.core.timebase import Timing
from diffbot_interception.core.trajectories import reference_state
from diffbot_interception.core.transform import tracking_error
from diffbot_interception.core.tunables import tunable

DIVERGED = 1e6  # |error| [m, rad] beyond which a run is stopped and costs +inf
#: the per-run statistics of the rollout, stats[i, ...] (all slots: core.metrics.S_*)
J_OWN, J_POSE, GUARDS, NONFINITE, DIVERGED_FLAG, N_VALID = (S_J_OWN, S_J_POSE, S_GUARDS,
                                                            S_NONFINITE, S_DIVERGED, S_N_VALID)
#: S[i]: true plant state (7), previous command (2), held odometry (x, y, theta, v, w)
_NS = 14


def _reference_table(tp, n_steps, dtc_ns, out):
    """out[k] = reference (x_r, y_r, theta_r, v_r, w_r) at t_k: the same for every run."""
    for k in range(n_steps + 1):
        ref = reference_state(tp, (k * dtc_ns) * 1e-9)
        for c in range(5):
            out[k, c] = ref[c]


@numba.njit(inline='always', **JIT_OPTIONS) if numba is not None else (lambda f: f)
def _step(k, n_steps, t, dt_c, x, y, th, v, w, p_r, p_l, v_prev, w_prev, mx, my, mth, rk,
          hist, n_sub, dtc_ns, dtp_ns, sp, tp, cp, lp, rp_nom, rp_true, dp, qp, pp):
    """Control step k of one run, from odometry (mx, my, mth): error transform, control law,
    command limits and (k < n_steps) the plant interval (:func:`.driver.drive_interval`).

    Returns (x_e, y_e, theta_e, theta_e_pose, v_c, w_c, guard, non-finite), then the
    plant state after the interval and that interval's (tau_R, tau_L, dv, dw, energy x 4).
    """
    x_r, y_r, th_r, v_r, w_r = rk
    x_e, y_e, th_e, th_p = tracking_error(sp, tp, t, mx, my, mth, x_r, y_r, th_r, v_r)
    v_c, w_c, g = control(t, x_e, y_e, th_e, v_r, w_r, cp)
    v_c, w_c, nf = limit_command(v_c, w_c, v_prev, w_prev, dt_c, lp)
    out = (x, y, th, v, w, p_r, p_l, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if k < n_steps:
        if pp[P_DELAY] != 0.0 or pp[P_CONTROL_DELAY] != 0.0:
            slot = k % hist.shape[0]
            hist[slot, 0], hist[slot, 1] = v_c, w_c
        out = drive_interval(x, y, th, v, w, p_r, p_l, v_c, w_c, hist, k * n_sub, n_sub, n_sub,
                             k * dtc_ns, dtp_ns, rp_nom, rp_true, dp, qp, pp)
    return (x_e, y_e, th_e, th_p, v_c, w_c, g, nf) + out


@numba.njit(inline='always', **JIT_OPTIONS) if numba is not None else (lambda f: f)
def _record(R, i, k, n_steps, s, ideal, o):
    """Write run i's sample k (state before the step, odometry, the :func:`_step` output
    ``o``) into the record arrays ``R``."""
    state, odom, err, thp, cmd, torque, pert, energy = R
    for c in range(5):
        state[i, k, c] = s[c]
        odom[i, k, c] = s[c] if ideal else s[9 + c]
    err[i, k, 0], err[i, k, 1], err[i, k, 2], thp[i, k] = o[0], o[1], o[2], o[3]
    cmd[i, k, 0], cmd[i, k, 1] = o[4], o[5]
    if k < n_steps:
        torque[i, k, 0], torque[i, k, 1], pert[i, k, 0], pert[i, k, 1] = o[15], o[16], o[17], o[18]
        energy[i, k, 0], energy[i, k, 1], energy[i, k, 2], energy[i, k, 3] = o[19], o[20], o[21], o[22]


def _rollout(lo, hi, S, H, tp, ref, V, n_steps, n_sub, dtc_ns, dtp_ns, rec, R, stats):
    """Simulate runs lo..hi-1, accumulating stats[i] (slots core.metrics.S_*).

    ``V`` = (SP, CP, LP, RPN, RPT, DP, QP, PP, MP), ``R`` = the record arrays (state, odom,
    err, theta_e_pose, cmd, torque, perturb, energy), written when ``rec``.  Step-major (for
    each control step, every run of the chunk) so that what depends on the step only (the
    reference row) is read once per step; each run's state lives in S[i] between steps
    (see _NS) and its command history in H[i] (core.driver).  With ideal sensing the
    error transform is given the true pose itself, so that the compiler shares its
    sin/cos(theta) with the inlined plant step.
    No refcounting (``_nrt=False``): the loop only reads and writes caller arrays.
    """
    SP, CP, LP, RPN, RPT, DP, QP, PP, MP = V
    dt_c = dtc_ns * 1e-9
    for k in range(n_steps + 1):
        t = (k * dtc_ns) * 1e-9
        rk = (ref[k, 0], ref[k, 1], ref[k, 2], ref[k, 3], ref[k, 4])  # scalars: kept in registers
        for i in range(lo, hi):
            st, s, pp = stats[i], S[i], PP[i]
            if st[S_DIVERGED] != 0.0:
                continue
            x, y, th, v, w, p_r, p_l, v_prev, w_prev = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8]
            ideal = ideal_sensing(pp)
            if ideal:
                o = _step(k, n_steps, t, dt_c, x, y, th, v, w, p_r, p_l, v_prev, w_prev, x, y, th,
                          rk, H[i], n_sub, dtc_ns, dtp_ns, SP[i], tp, CP[i], LP[i], RPN[i],
                          RPT[i], DP[i], QP[i], pp)
            else:
                if k % int(pp[P_ODOM_EVERY]) == 0:
                    s[9], s[10], s[11] = odometry(x, y, th, k, pp)
                    s[12], s[13] = v, w
                o = _step(k, n_steps, t, dt_c, x, y, th, v, w, p_r, p_l, v_prev, w_prev, s[9], s[10],
                          s[11], rk, H[i], n_sub, dtc_ns, dtp_ns, SP[i], tp, CP[i], LP[i], RPN[i],
                          RPT[i], DP[i], QP[i], pp)
            st[S_N_VALID] = k + 1
            accumulate(st, k, n_steps, t, dt_c, o[0], o[1], o[2], o[3], o[4], o[5], v_prev, w_prev, MP[i])
            if k < n_steps:
                st[S_GUARDS] += o[6]
                st[S_NONFINITE] += o[7]
                st[S_E2_R] += o[19]
                st[S_E2_L] += o[20]
                st[S_E1_R] += o[21]
                st[S_E1_L] += o[22]
            if rec:
                _record(R, i, k, n_steps, s, ideal, o)
            s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8] = (
                o[8], o[9], o[10], o[11], o[12], o[13], o[14], o[4], o[5])
            if not (abs(o[0]) < DIVERGED and abs(o[1]) < DIVERGED and math.isfinite(o[10])):
                st[S_DIVERGED] = 1.0


if numba is not None:
    _reference_table = numba.njit(cache=True, nogil=True)(_reference_table)
    _rollout = numba.njit(_nrt=False, **JIT_OPTIONS)(_rollout)
    _prange = numba.prange
    _jit_par = numba.njit(cache=True, parallel=True)
    _jit_serial = numba.njit(cache=True, nogil=True)
else:  # pragma: no cover
    _prange = range

    def _jit_par(fn):
        return fn

    _jit_serial = _jit_par


def _batch_py(S, H, TP, REF, V, n_steps, n_sub, dtc_ns, dtp_ns, rec, R, stats, n_chunks=1):
    """All runs, split into n_chunks contiguous chunks of rows, one per thread (prange).

    S (n, _NS) holds the initial state in its first 7 columns, H (n, HL, 2) zeros, stats
    (n, N_STATS) the values of core.metrics.init_stats.
    """
    n = S.shape[0]
    m = max(1, min(n_chunks, n))
    for c in _prange(m):
        _rollout(c * n // m, (c + 1) * n // m, S, H, TP, REF, V, n_steps, n_sub, dtc_ns, dtp_ns,
                 rec, R, stats)


#: numba's thread pool over chunks of rows; and the same loop on the calling thread only,
#: without the GIL, for callers that run several batches at once (study chunks)
_batch = _jit_par(_batch_py)
_batch_serial = _jit_serial(_batch_py)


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

    def value(self, name: str, i: int = 0) -> float:
        """The value tunable ``name`` had in run ``i`` (from the packed vectors)."""
        t = tunable(name)
        return float(self.vectors[VECTOR_OF[t.vector]][i, t.slot])

    def metrics(self, i: int, cfg) -> dict:
        """Run ``i``'s metrics.json entry from the in-loop stats (``cfg``: its labels)."""
        return stats_metrics(self.stats[i], cfg, self.dtc_ns)


def batch_arguments(vec, timing, record) -> tuple:
    """The arguments of :func:`_batch` (but n_chunks) for packed vectors ``vec`` under
    ``timing``: fresh state, history, record and stats arrays, and the reference table."""
    n = vec['CP'].shape[0]
    n_steps, n_sub, dtc, dtp = timing.n_steps, timing.n_sub, timing.dtc_ns, timing.dtp_ns
    m = n_steps + 1 if record else 1
    R = (np.zeros((n, m, 5)), np.zeros((n, m, 5)), np.zeros((n, m, 3)), np.zeros((n, m)),
         np.zeros((n, m, 2)), np.zeros((n, m, 2)), np.zeros((n, m, 2)), np.zeros((n, m, 4)))
    stats = np.zeros((n, N_STATS))
    init_stats(stats)
    S = np.zeros((n, _NS))
    S[:, :7] = vec['S0']
    H = np.zeros((n, history_length(vec['PP'], n_sub), 2))
    ref = np.zeros((n_steps + 1, 5))
    _reference_table(vec['TP'], n_steps, dtc, ref)
    V = tuple(np.ascontiguousarray(vec[k], dtype=np.float64) for k in VECTORS[1:])
    return S, H, vec['TP'], ref, V, n_steps, n_sub, dtc, dtp, bool(record), R, stats


def simulate_vectors(vec, timing, record=True, names=(), X=None, threads=None) -> SimResult:
    """Run the closed loop for each row of the packed vectors ``vec`` ({name: (n, k)} for
    :data:`VECTORS`, one ``TP`` (k,)) under one :class:`~.timebase.Timing`.

    ``threads=1`` runs on the calling thread and releases the GIL (so that several
    threads can simulate at once); otherwise numba's pool splits the rows.
    """
    args = batch_arguments(vec, timing, record)
    if threads == 1:
        _batch_serial(*args, 1)
    else:
        _batch(*args, numba.get_num_threads() if numba is not None else 1)
    ref, R, stats, dtc, m = args[3], args[10], args[11], timing.dtc_ns, args[10][0].shape[1]
    t = np.arange(m) * dtc * 1e-9  # = timing.step_time(k), vectorised
    # a row with a non-finite parameter is no controller at all: it costs +inf
    bad_row = ~np.isfinite(vec['CP']).all(axis=1) | ~np.isfinite(vec['SP']).all(axis=1)
    n = vec['CP'].shape[0]
    X = np.zeros((n, 0)) if X is None else np.atleast_2d(np.asarray(X, dtype=np.float64))
    state, odom, err, thp, cmd, torque, pert, energy = R
    return SimResult(t, ref if record else ref[:1], state, odom, err, thp, cmd, torque, pert,
                     energy, stats[:, J_OWN], stats[:, J_POSE], stats[:, GUARDS].astype(int),
                     stats[:, NONFINITE].astype(int), (stats[:, DIVERGED_FLAG] > 0) | bad_row,
                     n_valid=stats[:, N_VALID].astype(int), names=tuple(names), X=X,
                     vectors=vec, stats=stats, dtc_ns=dtc)


def simulate(cfg, names=(), X=None, record=True) -> SimResult:
    """Run the closed loop for each row of X (default: one run of ``cfg`` as it is)."""
    vec = batch_vectors(cfg, names, X)
    return simulate_vectors(vec, Timing.of(cfg.scenario), record, names, X)


def cost(cfg, names, X, variant='own') -> np.ndarray:
    """J_ITSE (27) for each row of X, shape (n,); +inf where a run diverged. For PSO."""
    res = simulate(cfg, names, X, record=False)
    J = res.J_own if variant == 'own' else res.J_pose
    return np.where(res.diverged | ~np.isfinite(J), np.inf, J)

"""The batch simulator's compiled loop, specialised to what a batch uses.

One loop body (:func:`_make_rollout`) is compiled per :class:`Variant`: the controller,
strategy and plant model that every run of the batch shares, and whether any run has
noisy or held odometry, a command delay, and whether the energy and the full in-loop
measures are wanted.  The variant's codes are closure constants, so numba's dead-branch
pruning removes what a batch leaves off before the kernels are inlined: a feature that
is off costs no time per step and no compile time, and a run compiles only its own
path.  ``ANY`` (or 1 for the flags) keeps the runtime dispatch on the packed vectors, for
a batch that mixes them (a study).  The operations on what is kept are the same in every
variant, so every variant gives the same numbers.

numba's on-disk cache keys a closure by its code and its constants: each variant is
cached apart, so the next process loads it.  Chunks of rows run on Python threads (the
loop releases the GIL), numba's thread count (``numba.get_num_threads()``) of them.
"""
from __future__ import annotations

import functools
import math
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numpy as np

from diffbot_interception.core._jit import JIT_OPTIONS, kernel, numba
from diffbot_interception.core.controllers import CODE, FOSMC, HPTC, KANAYAMA, control, fosmc, hptc, kanayama, saturated
from diffbot_interception.core.driver import (
    P_CONTROL_DELAY,
    P_DELAY,
    P_MODEL,
    P_NOISE_TH,
    P_NOISE_XY,
    P_ODOM_EVERY,
    delays,
    drive_interval_as,
    ideal_sensing,
    sensed_pose,
)
from diffbot_interception.core.metrics import (
    M_GOAL_TOL,
    S_DIVERGED,
    S_E1_L,
    S_E1_R,
    S_E2_L,
    S_E2_R,
    S_GUARDS,
    S_N_VALID,
    S_NONFINITE,
    S_SAT,
    accumulate,
    accumulate_itse,
)
from diffbot_interception.core.path_cost import accumulate_path, accumulate_path_stats, reference_step
from diffbot_interception.core.steady_error import KI_V, KI_W, mark_limited, steady_error, steady_error_on
from diffbot_interception.core.time_scaling import SP_LAG_SLOW, SP_LAG_STOP, scaled_reference
from diffbot_interception.core.transform import PREDICTION, STRATEGY_CODE, tracking_error, tracking_error_as
from diffbot_interception.core.unlimited import any_limited, limit_command_as

ANY = -1  #: a code the runs of a batch do not share: dispatched per run and step
DIVERGED = 1e6  # |error| [m, rad] beyond which a run is stopped and costs +inf
#: S[i]: true plant state (7), previous command (2), held odometry (x, y, theta, v, w),
#: the reference's time tau [s] and rate of a time-scaled run (core.time_scaling)
NS = 19
S_TAU, S_RATE = 14, 15
#: and the steady-error term's state (core.steady_error: two integrals, limited last step)
S_INT = 16


class Variant(NamedTuple):
    """What one compiled loop does (codes of core.controllers, core.transform, core.driver).

    controller, strategy, prediction, model: the shared code or ANY; sensing, delay: 1 if
    some run has non-ideal odometry / a command delay, else 0; energy, stats: 1 to
    integrate the wheel energy / every in-loop measure (0: only J_own, J_pose, guards,
    non-finite commands and divergence, what a cost needs); scaling: 1 if some run scales
    the reference's time (``scenario.lag_slow`` > 0, core.time_scaling), else 0; path: 1 to
    accumulate the path measures of core.path_cost (J_path), 0 to leave them out;
    integral: 1 if some run has the steady-error term on (core.steady_error), else 0;
    limits: 1 if some run has a bound of ``limits.*`` on or a static gain other than 1
    (core.unlimited), else 0; record: 1 if the loop may write the record arrays, 0 (a cost
    batch) to leave that code out.
    """

    controller: int = ANY
    strategy: int = ANY
    prediction: int = ANY
    sensing: int = 1
    delay: int = 1
    model: int = ANY
    energy: int = 1
    stats: int = 1
    scaling: int = 1
    path: int = 0
    integral: int = 1
    limits: int = 1
    record: int = 1


GENERIC = Variant()  #: every dispatch at run time: the loop as it was before the variants


def _shared(column) -> int:
    """The one value of ``column`` (n,) as an int code, or ANY if the rows differ."""
    col = np.asarray(column, dtype=np.float64)
    if col.size == 0 or not np.all(np.isfinite(col)) or not np.all(col == col[0]):
        return ANY
    return int(col[0])


def variant_of(vec, record: bool, measures: str = 'all', path: bool = False) -> Variant:
    """The :class:`Variant` for packed vectors ``vec`` (core.packing); ``measures`` 'all' or
    'cost' (J and divergence only, for PSO: no energy, no peaks, no T_c); ``path``: the
    path measures too."""
    if measures not in ('all', 'cost'):
        raise ValueError(f"measures must be 'all' or 'cost', got {measures!r}")
    sp, pp = vec['SP'], vec['PP']
    strategy, prediction = _shared(sp[:, STRATEGY_CODE]), _shared(sp[:, PREDICTION])
    if ANY in (strategy, prediction):
        strategy = prediction = ANY
    ideal = (pp[:, P_NOISE_XY] == 0.0) & (pp[:, P_NOISE_TH] == 0.0) & (pp[:, P_ODOM_EVERY] == 1.0)
    delayed = (pp[:, P_DELAY] != 0.0) | (pp[:, P_CONTROL_DELAY] != 0.0)
    full = int(measures == 'all')
    controller = _shared(vec['CP'][:, CODE])
    if record:  # a recorded run is one to look at, not a swarm: one loop for every law
        controller = strategy = prediction = ANY  # (diffbot simulate compiles it once)
    scaled = int((sp[:, SP_LAG_SLOW] > 0.0).any())
    return Variant(controller, strategy, prediction, int(not ideal.all()), int(delayed.any()),
                   _shared(pp[:, P_MODEL]), int(full or record), full, scaled, int(bool(path)),
                   int(((vec['CP'][:, KI_V] != 0.0) | (vec['CP'][:, KI_W] != 0.0)).any()),
                   int(any_limited(vec['LP'])), int(bool(record)))


@kernel
def _record(R, i, k, n_steps, s, ideal, o, r):
    """Write run i's sample k (state before the step, odometry, the step's output ``o``,
    the reference ``r`` it tracked) into the record arrays ``R``."""
    state, odom, err, thp, cmd, torque, pert, energy, refs = R
    for c in range(5):
        refs[i, k, c] = r[c]
    for c in range(5):
        state[i, k, c] = s[c]
        odom[i, k, c] = s[c] if ideal else s[9 + c]
    err[i, k, 0], err[i, k, 1], err[i, k, 2], thp[i, k] = o[0], o[1], o[2], o[3]
    cmd[i, k, 0], cmd[i, k, 1] = o[4], o[5]
    if k < n_steps:
        torque[i, k, 0], torque[i, k, 1], pert[i, k, 0], pert[i, k, 1] = o[15], o[16], o[17], o[18]
        energy[i, k, 0], energy[i, k, 1], energy[i, k, 2], energy[i, k, 3] = o[19], o[20], o[21], o[22]


def _make_rollout(CTRL, STRAT, PRED, SENSE, DELAY, MODEL, ENERGY, STATS, SCALE, PATHC, INTEG,  # noqa: C901, N803
                  LIMIT, REC):
    """The loop of one :class:`Variant` (its fields as closure constants, pruned by numba)."""
    def rollout(lo, hi, S, H, tp, ref, V, n_steps, n_sub, dtc_ns, dtp_ns, rec, R, stats, P, PS):
        """Simulate runs lo..hi-1, accumulating stats[i] (slots core.metrics.S_*).

        Step-major (each control step, every run of the chunk): the reference row is read
        once per step; run i's state lives in S[i] between steps (see NS), its command
        history in H[i].  With ideal sensing the error transform is given the true pose
        itself, so that the compiler shares its sin/cos(theta) with the plant step.  ``P``,
        ``PS``: the reference's path and arc lengths (core.path_cost), read if PATHC.
        """
        SP, CP, LP, RPN, RPT, DP, QP, PP, MP = V
        dt_c = dtc_ns * 1e-9
        for k in range(n_steps + 1):
            t = (k * dtc_ns) * 1e-9
            x_r, y_r, th_r, v_r, w_r = ref[k, 0], ref[k, 1], ref[k, 2], ref[k, 3], ref[k, 4]
            ds_ref = 0.0
            if PATHC:  # the reference's step, once for every run
                ds_ref = reference_step(ref, k)
            for i in range(lo, hi):
                st, s, pp, sp, cp = stats[i], S[i], PP[i], SP[i], CP[i]
                if st[S_DIVERGED] != 0.0:
                    continue
                x, y, th, v, w, p_r, p_l, v_prev, w_prev = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8]
                ideal, mx, my, mth = True, x, y, th
                if SENSE:
                    ideal = ideal_sensing(pp)
                    if not ideal:
                        if k % int(pp[P_ODOM_EVERY]) == 0:
                            s[9], s[10], s[11] = sensed_pose(x, y, th, k, pp)
                            s[12], s[13] = v, w
                        mx, my, mth = s[9], s[10], s[11]
                t_r, xr, yr, thr, vr, wr = t, x_r, y_r, th_r, v_r, w_r
                if SCALE:
                    if sp[SP_LAG_SLOW] > 0.0:
                        t_r, s[S_RATE], xr, yr, thr, vr, wr = scaled_reference(
                            k, s[S_TAU], s[S_RATE], dt_c, tp, mx, my, sp[SP_LAG_SLOW], sp[SP_LAG_STOP])
                        s[S_TAU] = t_r
                if STRAT == ANY:
                    x_e, y_e, th_e, th_p = tracking_error(sp, tp, t_r, mx, my, mth, xr, yr, thr, vr)
                else:
                    x_e, y_e, th_e, th_p = tracking_error_as(STRAT, PRED, sp, tp, t_r, mx, my, mth,
                                                             xr, yr, thr, vr)
                if CTRL == FOSMC:
                    v0, w0, g = fosmc(x_e, y_e, th_e, vr, wr, cp)
                elif CTRL == HPTC:
                    v0, w0, g = hptc(t_r, x_e, y_e, th_e, vr, wr, cp)
                elif CTRL == KANAYAMA:
                    v0, w0, g = kanayama(x_e, y_e, th_e, vr, wr, cp)
                else:
                    v0, w0, g = control(t_r, x_e, y_e, th_e, vr, wr, cp)
                integ = False
                if INTEG:
                    integ = steady_error_on(cp)
                if integ:  # the steady-error term (core.steady_error), before the limits
                    dv, dw = steady_error(x_e, y_e, th_e, dt_c, cp, s, S_INT)
                    v0, w0 = v0 + dv, w0 + dw
                v_c, w_c, nf = limit_command_as(LIMIT, v0, w0, v_prev, w_prev, dt_c, LP[i])
                if integ:
                    mark_limited(s, S_INT, nf != 0 or saturated(v0, w0, v_c, w_c, LP[i]))
                plant = (x, y, th, v, w, p_r, p_l, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
                if k < n_steps:
                    if DELAY:
                        delayed = delays(pp)
                        if delayed:
                            slot = k % H[i].shape[0]
                            H[i][slot, 0], H[i][slot, 1] = v_c, w_c
                        plant = drive_interval_as(MODEL, delayed, ENERGY, x, y, th, v, w, p_r, p_l,
                                                  v_c, w_c, H[i], k * n_sub, n_sub, n_sub, k * dtc_ns,
                                                  dtp_ns, RPN[i], RPT[i], DP[i], QP[i], pp)
                    else:
                        plant = drive_interval_as(MODEL, False, ENERGY, x, y, th, v, w, p_r, p_l,
                                                  v_c, w_c, H[i], k * n_sub, n_sub, n_sub, k * dtc_ns,
                                                  dtp_ns, RPN[i], RPT[i], DP[i], QP[i], pp)
                st[S_N_VALID] = k + 1
                if STATS:
                    accumulate(st, k, n_steps, t, dt_c, x_e, y_e, th_e, th_p, v_c, w_c, v_prev,
                               w_prev, MP[i])
                else:
                    accumulate_itse(st, k, n_steps, t, dt_c, x_e, y_e, th_e, th_p)
                if PATHC:
                    d = accumulate_path(st, k, n_steps, t, dt_c, P, PS, ds_ref, MP[i][M_GOAL_TOL], x, y)
                    if STATS:
                        accumulate_path_stats(st, t, d, PS[PS.shape[0] - 1], MP[i][M_GOAL_TOL])
                if k < n_steps:
                    st[S_GUARDS] += g
                    st[S_NONFINITE] += nf
                    if STATS and nf == 0 and saturated(v0, w0, v_c, w_c, LP[i]):
                        st[S_SAT] += 1.0
                    if ENERGY:
                        st[S_E2_R] += plant[11]
                        st[S_E2_L] += plant[12]
                        st[S_E1_R] += plant[13]
                        st[S_E1_L] += plant[14]
                if REC and rec:
                    _record(R, i, k, n_steps, s, ideal, (x_e, y_e, th_e, th_p, v_c, w_c, g, nf) + plant,
                            (xr, yr, thr, vr, wr))
                s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8] = (
                    plant[0], plant[1], plant[2], plant[3], plant[4], plant[5], plant[6], v_c, w_c)
                if not (abs(x_e) < DIVERGED and abs(y_e) < DIVERGED and math.isfinite(plant[2])):
                    st[S_DIVERGED] = 1.0

    if numba is None:  # pragma: no cover
        return rollout
    return numba.njit(_nrt=False, **JIT_OPTIONS)(rollout)


@functools.lru_cache(maxsize=None)
def rollout_kernel(variant: Variant):
    """The compiled loop of ``variant`` (compiled, or loaded from the cache, on first call)."""
    return _make_rollout(*(int(f) for f in variant))


@functools.lru_cache(maxsize=None)
def _pool(workers: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix='diffbot-sim')


def run_batch(variant: Variant, args: tuple, n_chunks: int = 1) -> None:
    """Run the loop of ``variant`` over every row of ``args`` (simulate.batch_arguments), in
    n_chunks contiguous chunks of rows on as many threads (1: the calling thread only)."""
    fn = rollout_kernel(variant)
    n = args[0].shape[0]
    m = max(1, min(int(n_chunks), n))
    if m == 1:
        fn(0, n, *args)
        return
    fn(0, 0, *args)  # compile or load it here, before the threads call it
    futures = [_pool(m).submit(fn, c * n // m, (c + 1) * n // m, *args) for c in range(m)]
    for f in futures:
        f.result()

"""The batch simulator's loop for Nav2's path followers (``controller.name``: rpp, graceful, mppi).

The same closed loop as :mod:`.rollout`'s for the tracking laws, with the control law
swapped for a follower's kernel (:func:`.followers.rpp.rpp_step`,
:func:`.followers.graceful.graceful_step`, :func:`.followers.mppi.mppi_step`: the functions
the controller node calls): the sensed pose (noise, held odometry: core.driver) and the
odometry's twist go in, the follower's (v, w) goes through the same command limits
(:func:`.controllers.limit_command`), the same driver (:func:`.driver.drive_interval_as`,
both plant models, the command delay), and the same in-loop measures
(:func:`.metrics.accumulate`, with the tracking error of the ``reference`` strategy, so
J_own = J_pose: the strategies do not apply to a follower) plus the path measures of
:mod:`.path_cost` and the steps at which a limit acted (:func:`.controllers.saturated`).
A status other than FOLLOWING / ROTATING (goal reached, no valid control) commands (0, 0),
as Nav2's controller server stops the robot; no valid control is counted as a guard.

The follower's path is the reference's plan laid out as the controller node lays it out
(:func:`.followers.plan_path.plan_path` over the run's samples), so a lockstep run with a
follower equals this loop; J_path is measured on the reference's path
(:func:`.path_cost.reference_path`), as for every controller.  MPPI's noise is seeded per run
by ``sensing.seed`` (in the node too), so a run gives the same numbers alone or in any
batch; it uses the identified lag of ``mppi.model_*`` when set (its own kernel).  Runs are
simulated run after run (each run's follower state stays in cache); one loop is compiled
per :class:`FollowVariant`, lazily: a batch of tracking laws never compiles it.
"""
from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from diffbot_interception.core._jit import JIT_OPTIONS, numba
from diffbot_interception.core.controllers import CODE, limit_command, saturated
from diffbot_interception.core.driver import P_ODOM_EVERY, P_SEED, delays, drive_interval_as, ideal_sensing, sensed_pose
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
)
from diffbot_interception.core.path_cost import accumulate_path, accumulate_path_stats, reference_step
from diffbot_interception.core.rollout import DIVERGED, _record
from diffbot_interception.core.spec import CONTROLLERS
from diffbot_interception.core.transform import REFERENCE, tracking_error_as

RPP, GRACEFUL, MPPI = (CONTROLLERS.index(c) for c in ('rpp', 'graceful', 'mppi'))
NO_VALID_CONTROL = 3  # core.followers.path_follow (not imported: it would load the kernels)


class FollowVariant(NamedTuple):
    """What one compiled follower loop does: the follower's code (RPP, GRACEFUL, MPPI), the
    plant model's code (core.driver, or -1: per run), and 1 if some run has non-ideal
    odometry / a command delay / wants the wheel energy."""

    follower: int
    model: int = -1
    sensing: int = 1
    delay: int = 1
    energy: int = 1


def _follower_call(FOLLOWER):  # noqa: N803
    """The kernel call of one follower as a compiled function of the loop's arguments."""
    if FOLLOWER == RPP:
        from diffbot_interception.core.followers.rpp import rpp_step as step

        def call(x, y, th, v, w, dt, path, fp, fst, seq, aux, noise, cv, summ, costs):
            return step(x, y, th, v, w, dt, path, fp, fst)
    elif FOLLOWER == GRACEFUL:
        from diffbot_interception.core.followers.graceful import graceful_step as step

        def call(x, y, th, v, w, dt, path, fp, fst, seq, aux, noise, cv, summ, costs):
            return step(x, y, th, v, w, path, fp, fst)
    else:
        from diffbot_interception.core.followers.mppi import mppi_step as step

        def call(x, y, th, v, w, dt, path, fp, fst, seq, aux, noise, cv, summ, costs):
            return step(x, y, th, v, w, dt, path, fp, seq, aux, noise, cv, summ, costs)
    if numba is None:  # pragma: no cover
        return call
    return numba.njit(forceinline=True, **JIT_OPTIONS)(call)


def _make_follow(FOLLOWER, MODEL, SENSE, DELAY, ENERGY):  # noqa: C901, N803
    """The loop of one :class:`FollowVariant` (its fields as closure constants)."""
    call = _follower_call(FOLLOWER)

    def follow(lo, hi, S, H, tp, ref, V, F, n_steps, n_sub, dtc_ns, dtp_ns, rec, R, stats):
        """Simulate runs lo..hi-1 (``F`` = (path, s, fpath, FP, FST, SEQ, AUX, NOISE, CV, SUMM,
        COSTS): the path J_path is measured on and its arc lengths, the follower's path
        (core.followers.plan_path, as the controller node lays it out), per-run follower
        parameters and state, and one set of MPPI work arrays, shared by the runs in turn)."""
        SP, CP, LP, RPN, RPT, DP, QP, PP, MP = V
        path, s_path, fpath, FP, FST, SEQ, AUX, NOISE, CV, SUMM, COSTS = F
        dt_c = dtc_ns * 1e-9
        for i in range(lo, hi):
            st, s, pp, sp = stats[i], S[i], PP[i], SP[i]
            for k in range(n_steps + 1):
                t = (k * dtc_ns) * 1e-9
                x, y, th, v, w, p_r, p_l, v_prev, w_prev = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8]
                ideal, mx, my, mth, mv, mw = True, x, y, th, v, w
                if SENSE:
                    ideal = ideal_sensing(pp)
                    if not ideal:
                        if k % int(pp[P_ODOM_EVERY]) == 0:
                            s[9], s[10], s[11] = sensed_pose(x, y, th, k, pp)
                            s[12], s[13] = v, w
                        mx, my, mth, mv, mw = s[9], s[10], s[11], s[12], s[13]
                x_e, y_e, th_e, th_p = tracking_error_as(REFERENCE, 0.0, sp, tp, t, mx, my, mth,
                                                         ref[k, 0], ref[k, 1], ref[k, 2], ref[k, 3])
                v0, w0, status = call(mx, my, mth, mv, mw, dt_c, fpath, FP[i], FST[i], SEQ[i],
                                      AUX[i], NOISE[i], CV, SUMM, COSTS)
                g = 1 if status == NO_VALID_CONTROL else 0
                v_c, w_c, nf = limit_command(v0, w0, v_prev, w_prev, dt_c, LP[i])
                plant = (x, y, th, v, w, p_r, p_l, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
                if k < n_steps:
                    delayed = False
                    if DELAY:
                        delayed = delays(pp)
                        if delayed:
                            slot = k % H[i].shape[0]
                            H[i][slot, 0], H[i][slot, 1] = v_c, w_c
                    plant = drive_interval_as(MODEL, delayed, ENERGY, x, y, th, v, w, p_r, p_l,
                                              v_c, w_c, H[i], k * n_sub, n_sub, n_sub, k * dtc_ns,
                                              dtp_ns, RPN[i], RPT[i], DP[i], QP[i], pp)
                st[S_N_VALID] = k + 1
                accumulate(st, k, n_steps, t, dt_c, x_e, y_e, th_e, th_p, v_c, w_c, v_prev,
                           w_prev, MP[i])
                d = accumulate_path(st, k, n_steps, t, dt_c, path, s_path, reference_step(ref, k),
                                    MP[i][M_GOAL_TOL], x, y)
                accumulate_path_stats(st, t, d, s_path[s_path.shape[0] - 1], MP[i][M_GOAL_TOL])
                if k < n_steps:
                    st[S_GUARDS] += g
                    st[S_NONFINITE] += nf
                    if nf == 0 and saturated(v0, w0, v_c, w_c, LP[i]):
                        st[S_SAT] += 1.0
                    if ENERGY:
                        st[S_E2_R] += plant[11]
                        st[S_E2_L] += plant[12]
                        st[S_E1_R] += plant[13]
                        st[S_E1_L] += plant[14]
                if rec:
                    _record(R, i, k, n_steps, s, ideal, (x_e, y_e, th_e, th_p, v_c, w_c, g, nf) + plant,
                            (ref[k, 0], ref[k, 1], ref[k, 2], ref[k, 3], ref[k, 4]))
                s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8] = (
                    plant[0], plant[1], plant[2], plant[3], plant[4], plant[5], plant[6], v_c, w_c)
                if not (abs(x_e) < DIVERGED and abs(y_e) < DIVERGED and math.isfinite(plant[2])):
                    st[S_DIVERGED] = 1.0
                    break

    if numba is None:  # pragma: no cover
        return follow
    return numba.njit(**JIT_OPTIONS)(follow)


@functools.lru_cache(maxsize=None)
def follow_kernel(variant: FollowVariant):
    """The compiled follower loop of ``variant`` (compiled, or loaded from the cache, on first call)."""
    return _make_follow(*(int(f) for f in variant))


def follower_arrays(code: int, FP: np.ndarray, PP: np.ndarray, path, s, fpath) -> tuple:
    """``F`` of the loop: per-run state from each follower's own constructor (MPPI's seeded by
    the run's ``sensing.seed``), and the MPPI work arrays (one set; empty for RPP, Graceful)."""
    n = FP.shape[0]
    FST = np.zeros((n, 4))
    z3, z2, z1 = np.zeros((n, 1, 2)), np.zeros((n, 1)), np.zeros((n, 1, 1, 2))
    SEQ, AUX, NOISE = z3, z2, z1
    if code == GRACEFUL:
        from diffbot_interception.core.followers.graceful import graceful_state
        FST[:, :graceful_state().shape[0]] = graceful_state()
    elif code == MPPI:
        from diffbot_interception.core.followers.mppi_params import AL_STEP, BATCH_SIZE, TIME_STEPS, mppi_state
        shape = FP[:, [BATCH_SIZE, TIME_STEPS, AL_STEP]]
        if not np.all(shape == shape[0]):
            raise ValueError('the runs of an mppi batch must share mppi.batch_size, mppi.time_steps '
                             'and mppi.PathAlignCritic.trajectory_point_step')
        states = [mppi_state(FP[i], int(PP[i, P_SEED])) for i in range(n)]
        SEQ, AUX, NOISE = (np.ascontiguousarray(np.stack(a)) for a in zip(*states))
    return (path, s, np.ascontiguousarray(fpath), np.ascontiguousarray(FP), FST, SEQ, AUX, NOISE)


def _scratch(code: int, FP) -> tuple:
    """One set of MPPI work arrays (CV, SUMM, COSTS) for the runs of one thread."""
    if code != MPPI:
        return np.zeros((1, 1, 2)), np.zeros((1, 1)), np.zeros(1)
    from diffbot_interception.core.followers.mppi_params import mppi_scratch
    return mppi_scratch(FP[0])


def follow_variant_of(vec) -> FollowVariant:
    """The :class:`FollowVariant` of packed vectors ``vec`` (a follower's: core.packing)."""
    from diffbot_interception.core.rollout import variant_of
    v = variant_of(vec, False)
    return FollowVariant(int(vec['CP'][0, CODE]), v.model, v.sensing, v.delay, 1)


def run_follow_batch(variant: FollowVariant, args: tuple, F: tuple, n_chunks: int = 1) -> None:
    """Run the follower loop of ``variant`` over every row of ``args``
    (simulate.batch_arguments) with follower arrays ``F`` (:func:`follower_arrays`), in
    n_chunks contiguous chunks of rows on as many threads, each with its own work arrays."""
    from diffbot_interception.core.rollout import _pool
    fn = follow_kernel(variant)
    S, H, tp, ref, V, n_steps, n_sub, dtc, dtp, rec, R, stats = args
    n = S.shape[0]
    m = max(1, min(int(n_chunks), n))

    def chunk(c):
        Fc = F + _scratch(variant.follower, F[3])
        fn(c * n // m, (c + 1) * n // m, S, H, tp, ref, V, Fc, n_steps, n_sub, dtc, dtp, rec, R, stats)

    if m == 1:
        chunk(0)
        return
    fn(0, 0, S, H, tp, ref, V, F + _scratch(variant.follower, F[3]), n_steps, n_sub, dtc, dtp, rec, R, stats)
    for f in [_pool(m).submit(chunk, c) for c in range(m)]:
        f.result()

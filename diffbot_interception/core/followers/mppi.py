"""MPPI (model predictive path integral control) on the unicycle, as Nav2 Jazzy's.

Sources: ros-navigation/navigation2, branch jazzy, commit f4108e5b1c2b,
``nav2_mppi_controller``: ``src/optimizer.cpp`` (``evalControl``, ``optimize``,
``updateControlSequence``, ``applyControlSequenceConstraints``, ``integrateStateVelocities``,
``shiftControlSequence``), ``include/.../motion_models.hpp`` (``predict``),
``src/noise_generator.cpp``, ``tools/utils.hpp`` (``savitskyGolayFilter``), README.md.
Papers, as that README cites them: G. Williams et al., "Aggressive driving with model
predictive path integral control", ICRA 2016 (IEEE document 7487277), and, for gamma,
G. Williams et al., "Information theoretic model predictive control: theory and
applications to autonomous driving", IEEE T-RO 2018, section III-D-2.  Critics: :mod:`.mppi_critics`;
parameters: :mod:`.mppi_params`.

One call, robot at (x, y, theta) [m, m, rad] with measured (v0, w0) [m/s, rad/s], warm
start U = (u_0..u_{T-1}), u = (v, w), B samples, T steps of dt = ``model_dt`` [s]:

1. noise eps_b,t ~ N(0, diag(vx_std^2, wz_std^2)) (drawn once per reset, or every call with
   ``regenerate_noises``; xorshift64 + Marsaglia's polar method from the seeded state in
   the state vector, no global RNG);
2. rollout (Nav2's DiffDrive): velocities V_0 = (v0, w0), V_t = c_b,t-1 for t >= 1 with
   c = u + eps clipped to V_{t-1} + dt [ax_min, ax_max] (|dw| <= dt az_max);
   yaw_t = theta + dt sum_{k<=t} w_k,  x_t = x + dt sum_{k<=t} v_k cos(yaw_{k-1}) (y: sin);
   with an identified lag (tau_v, tau_w, delay > 0): V_{t+1} = lag(V_t, c(t dt - delay)),
   the exact first-order step of :func:`.velocity_lag.lag_segment`, commands before now from
   those sent, positions by the trapezoid rule;
3. costs S_b = critics (path follow, path angle, goal) + gamma sum_t
   [u_t,v (c_b,t,v - u_t,v) / vx_std^2 + u_t,w (c_b,t,w - u_t,w) / wz_std^2];
4. softmax: w_b = exp(-(S_b - min S) / temperature) / sum; u_t = sum_b w_b c_b,t;
   clip v to [vx_min, vx_max], |w| to wz_max, then the acceleration limits along t;
5. Savitzky-Golay (quadratic, 9 points, with the 4 last commands as history);
6. command u_k: k = 1 when the sequence is shifted by a whole step (Nav2), else 0; the warm
   start is shifted by f = period / dt (f = 1: Nav2's roll by one, last step repeated).

Floats are float64 (Nav2: float32).  The path align critic is there but off by default
(the brief's three critics).  Left out (they need a costmap or are not for a differential
robot): obstacle / cost / constraint / prefer-forward / twirling / goal-angle critics,
fallback retries, the Omni and Ackermann models.
"""
from __future__ import annotations

import math

import numpy as np

from diffbot_interception.core._jit import JIT_OPTIONS, kernel, numba
from diffbot_interception.core.followers.mppi_critics import (
    furthest_reached,
    goal_cost,
    path_align_cost,
    path_angle_cost,
    path_follow_cost,
    pose_point_angle,
)
from diffbot_interception.core.followers.mppi_params import (
    A_CALLS,
    A_GOAL_XY,
    A_INDEX,
    A_NOISE_READY,
    A_RNG_HI,
    A_RNG_LO,
    A_SENT,
    AL_ENABLED,
    AL_OFFSET,
    AL_ORIENTATIONS,
    AL_POWER,
    AL_STEP,
    AL_THRESHOLD,
    AL_WEIGHT,
    AX_MAX,
    AX_MIN,
    AZ_MAX,
    BATCH_SIZE,
    G_POWER,
    G_THRESHOLD,
    G_WEIGHT,
    GAMMA,
    ITERATION_COUNT,
    MAX_SEARCH_DIST,
    MODEL_DELAY,
    MODEL_DT,
    MODEL_TAU_V,
    MODEL_TAU_W,
    N_AUX,
    PA_MAX_ANGLE,
    PA_MODE,
    PA_OFFSET,
    PA_POWER,
    PA_THRESHOLD,
    PA_WEIGHT,
    PF_OFFSET,
    PF_POWER,
    PF_THRESHOLD,
    PF_WEIGHT,
    PRUNE_DISTANCE,
    REGENERATE_NOISES,
    S_STRIDED,
    SENT_LEN,
    SHIFT,
    TEMPERATURE,
    TIME_STEPS,
    VX_MAX,
    VX_MIN,
    VX_STD,
    WZ_MAX,
    WZ_STD,
    XY_GOAL_TOL,
    YAW_GOAL_TOL,
    mppi_scratch,
    mppi_state,
)
from diffbot_interception.core.followers.mppi_rollout import rollout_lag, rollout_nav2, savitzky_golay
from diffbot_interception.core.followers.path_follow import FOLLOWING, first_after_distance, goal_distance, step_start


def _njit(fn):
    return numba.njit(**JIT_OPTIONS)(fn) if numba is not None else fn


@kernel
def _uniform(s):
    """One xorshift64 step of the state s: (new state, uniform in (-1, 1))."""
    s ^= s << np.uint64(13)
    s ^= s >> np.uint64(7)
    s ^= s << np.uint64(17)
    return s, (float(s >> np.uint64(11)) + 0.5) * (2.0 / 9007199254740992.0) - 1.0


@_njit
def draw_noise(noise, aux, std_v, std_w):
    """Fill noise (B, T, 2) with N(0, std^2) per channel (Marsaglia's polar method on
    xorshift64 uniforms) from the generator state in aux, which it advances."""
    s = (np.uint64(aux[A_RNG_HI]) << np.uint64(32)) | np.uint64(aux[A_RNG_LO])
    for b in range(noise.shape[0]):
        for t in range(noise.shape[1]):
            q = 2.0
            while q >= 1.0 or q == 0.0:
                s, u1 = _uniform(s)
                s, u2 = _uniform(s)
                q = u1 * u1 + u2 * u2
            f = math.sqrt(-2.0 * math.log(q) / q)
            noise[b, t, 0] = std_v * u1 * f
            noise[b, t, 1] = std_w * u2 * f
    aux[A_RNG_HI] = float(s >> np.uint64(32))
    aux[A_RNG_LO] = float(s & np.uint64(0xFFFFFFFF))


@_njit
def score(x, y, th, path, i0, i1, summ, costs, mp):
    """costs[b] = the critics' sum for the trajectory summaries ``summ`` (see mppi_critics)."""
    d_goal = goal_distance(path, i0, x, y)  # along the path too (core.followers.path_follow)
    for b in range(costs.shape[0]):
        costs[b] = 0.0
    pf_on = mp[PF_WEIGHT] > 0.0 and i1 - i0 >= 2 and not d_goal < mp[PF_THRESHOLD]
    pa_on = mp[PA_WEIGHT] > 0.0 and not d_goal < mp[PA_THRESHOLD]
    al_on = mp[AL_ENABLED] != 0.0 and not d_goal < mp[AL_THRESHOLD]
    if pf_on or pa_on or al_on:
        f = furthest_reached(summ, path, i0, i1)
        if pf_on:
            k = min(f + int(mp[PF_OFFSET]), i1 - 1)
            for b in range(costs.shape[0]):
                costs[b] += path_follow_cost(summ[b, 0], summ[b, 1], path[k, 0], path[k, 1],
                                             mp[PF_WEIGHT], mp[PF_POWER])
        k = min(f + int(mp[PA_OFFSET]), i1 - 1)
        mode = int(mp[PA_MODE])
        if pa_on and pose_point_angle(x, y, th, path[k, 0], path[k, 1], mode,
                                      path[k, 2]) >= mp[PA_MAX_ANGLE]:
            for b in range(costs.shape[0]):
                costs[b] += path_angle_cost(summ[b, 0], summ[b, 1], summ[b, 2], path[k, 0],
                                            path[k, 1], path[k, 2], mode, mp[PA_WEIGHT], mp[PA_POWER])
        size = f - i0  # Nav2: the window's poses before the furthest reached
        if al_on and size >= max(int(mp[AL_OFFSET]), 1):
            for b in range(costs.shape[0]):
                costs[b] += path_align_cost(summ, b, path, i0, size, mp[AL_ORIENTATIONS] != 0.0,
                                            mp[AL_WEIGHT], mp[AL_POWER])
    if mp[G_WEIGHT] > 0.0 and d_goal < mp[G_THRESHOLD]:
        for b in range(costs.shape[0]):
            costs[b] += goal_cost(summ[b, 3], mp[G_WEIGHT], mp[G_POWER])


@_njit
def softmax_update(seq, cv, costs, mp):
    """Nav2's ``updateControlSequence``: control cost, softmax, weighted mean, limits."""
    nb, nt = cv.shape[0], cv.shape[1]
    gv, gw = mp[GAMMA] / mp[VX_STD] ** 2, mp[GAMMA] / mp[WZ_STD] ** 2
    c_min = math.inf
    for b in range(nb):
        s = 0.0
        for t in range(nt):
            s += gv * seq[t, 0] * (cv[b, t, 0] - seq[t, 0]) + gw * seq[t, 1] * (cv[b, t, 1] - seq[t, 1])
        costs[b] += s
        c_min = min(c_min, costs[b])
    total = 0.0
    for b in range(nb):
        costs[b] = math.exp(-(costs[b] - c_min) / mp[TEMPERATURE])
        total += costs[b]
    for t in range(nt):
        seq[t, 0], seq[t, 1] = 0.0, 0.0
    for b in range(nb):
        wb = costs[b] / total
        for t in range(nt):
            seq[t, 0] += wb * cv[b, t, 0]
            seq[t, 1] += wb * cv[b, t, 1]
    constrain_sequence(seq, mp)


@_njit
def constrain_sequence(seq, mp):
    """Nav2's ``applyControlSequenceConstraints``: velocity bounds, then accelerations along t."""
    dt = mp[MODEL_DT]
    for t in range(seq.shape[0]):
        seq[t, 0] = min(max(seq[t, 0], mp[VX_MIN]), mp[VX_MAX])
        seq[t, 1] = min(max(seq[t, 1], -mp[WZ_MAX]), mp[WZ_MAX])
        if t > 0:
            vl, wl = seq[t - 1, 0], seq[t - 1, 1]
            if vl > 0.0:
                seq[t, 0] = min(max(seq[t, 0], vl + dt * mp[AX_MIN]), vl + dt * mp[AX_MAX])
            else:
                seq[t, 0] = min(max(seq[t, 0], vl - dt * mp[AX_MAX]), vl - dt * mp[AX_MIN])
            seq[t, 1] = min(max(seq[t, 1], wl - dt * mp[AZ_MAX]), wl + dt * mp[AZ_MAX])


@_njit
def shift_sequence(seq, f):
    """Warm start for the next call: u_t <- u(t + f) by linear interpolation, f in [0, 1]
    (f = 1 is Nav2's roll by one step with the last step repeated)."""
    nt = seq.shape[0]
    for t in range(nt - 1):
        for c in range(2):
            seq[t, c] += f * (seq[t + 1, c] - seq[t, c])


@_njit
def check_arrays(mp, seq, aux, noise, cv, summ, costs):
    """Raise ValueError unless the state and work arrays have the shapes ``mp`` implies
    (the kernels do not check bounds: a wrong shape would write outside an array)."""
    nb, nt = int(mp[BATCH_SIZE]), int(mp[TIME_STEPS])
    m = -(-nt // int(mp[AL_STEP]))
    if (seq.shape[0] != nt or seq.shape[1] != 2 or aux.shape[0] != N_AUX
            or noise.shape[0] != nb or noise.shape[1] != nt or noise.shape[2] != 2
            or cv.shape[0] != nb or cv.shape[1] != nt or cv.shape[2] != 2
            or summ.shape[0] != nb or summ.shape[1] != S_STRIDED + 3 * m or costs.shape[0] != nb):
        raise ValueError('mppi: state or work arrays do not match batch_size / time_steps '
                         '(make them with mppi_state and mppi_scratch)')


@_njit
def mppi_step(x, y, th, v, w, period, path, mp, seq, aux, noise, cv, summ, costs):
    """One MPPI command: (v_c [m/s], w_c [rad/s], status) for the pose (x [m], y [m],
    th [rad]), the measured (v [m/s], w [rad/s]) and the control period [s].

    ``path`` (n, 3) float64; ``mp`` from :func:`.mppi_params.pack_mppi`; the state
    ``seq, aux, noise`` from :func:`.mppi_params.mppi_state` and the work arrays
    ``cv, summ, costs`` from :func:`.mppi_params.mppi_scratch` (all updated in place).
    """
    check_arrays(mp, seq, aux, noise, cv, summ, costs)
    if path.shape[0] < 1 or path.shape[1] < 3:
        raise ValueError('mppi: path must be an array (n, 3) with n >= 1')
    if not period > 0.0:
        raise ValueError('mppi: the control period must be > 0 [s]')
    status, i0 = step_start(x, y, th, v, w, path, mp[XY_GOAL_TOL], mp[YAW_GOAL_TOL],
                            mp[MAX_SEARCH_DIST], aux, A_GOAL_XY, A_INDEX)
    if status != FOLLOWING:
        return 0.0, 0.0, status
    i1 = first_after_distance(path, i0, mp[PRUNE_DISTANCE])
    lag = mp[MODEL_TAU_V] > 0.0 or mp[MODEL_TAU_W] > 0.0 or mp[MODEL_DELAY] > 0.0
    n = path.shape[0]
    gx, gy = path[n - 1, 0], path[n - 1, 1]
    goal_on = mp[G_WEIGHT] > 0.0 and goal_distance(path, i0, x, y) < mp[G_THRESHOLD]  # as score's
    for _ in range(int(mp[ITERATION_COUNT])):
        if aux[A_NOISE_READY] == 0.0 or mp[REGENERATE_NOISES] != 0.0:
            draw_noise(noise, aux, mp[VX_STD], mp[WZ_STD])
            aux[A_NOISE_READY] = 1.0
        if lag:
            rollout_lag(x, y, th, v, w, period, gx, gy, goal_on, seq, noise, cv, summ, aux, mp)
        else:
            rollout_nav2(x, y, th, v, w, gx, gy, goal_on, seq, noise, cv, summ, mp)
        score(x, y, th, path, i0, i1, summ, costs, mp)
        softmax_update(seq, cv, costs, mp)
    f = 0.0
    if mp[SHIFT] != 0.0:
        f = min(max(period / mp[MODEL_DT], 0.0), 1.0)
    whole = abs(f - 1.0) < 1e-6
    k = 1 if whole and not lag else 0
    savitzky_golay(seq, aux, k, cv)
    vc, wc = seq[k, 0], seq[k, 1]
    for j in range(2 * SENT_LEN - 1, 1, -1):  # the delay line of sent commands
        aux[A_SENT + j] = aux[A_SENT + j - 2]
    aux[A_SENT], aux[A_SENT + 1] = vc, wc
    aux[A_CALLS] += 1.0
    if f > 0.0:
        shift_sequence(seq, 1.0 if whole else f)
    return vc, wc, FOLLOWING


class Mppi:
    """MPPI for a node: the state and work arrays of one robot around :func:`mppi_step`.

    ``Mppi(pack_mppi({...}), seed).step(x, y, th, v, w, period, path)`` -> (v_c, w_c,
    status); :meth:`reset` on a new plan (Nav2's ``reset``: zero warm start, fresh noise
    from the generator's current state, so a run is reproducible from its seed).
    """

    def __init__(self, mp, seed: int = 0):
        self.mp = np.ascontiguousarray(mp, dtype=np.float64)
        self.seq, self.aux, self.noise = mppi_state(self.mp, seed)
        self.cv, self.summ, self.costs = mppi_scratch(self.mp)

    def reset(self) -> None:
        hi, lo = self.aux[A_RNG_HI], self.aux[A_RNG_LO]
        self.seq[:] = 0.0
        self.aux[:] = 0.0
        self.aux[A_RNG_HI], self.aux[A_RNG_LO] = hi, lo

    def step(self, x, y, th, v, w, period, path):
        """One command (v_c [m/s], w_c [rad/s], status); path (n, 3) float64, period > 0 [s]."""
        if not period > 0.0:
            raise ValueError(f'mppi: the control period must be > 0 [s], got {period!r}')
        return mppi_step(float(x), float(y), float(th), float(v), float(w), float(period), path,
                         self.mp, self.seq, self.aux, self.noise, self.cv, self.summ, self.costs)

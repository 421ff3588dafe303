"""MPPI's rollouts (Nav2's DiffDrive model, and with an identified velocity lag) and its
Savitzky-Golay smoothing.  Equations: :mod:`.mppi`'s docstring, steps 2 and 5.

Sources: ros-navigation/navigation2, branch jazzy, commit f4108e5b1c2b,
``nav2_mppi_controller/include/nav2_mppi_controller/motion_models.hpp`` (``predict``),
``src/optimizer.cpp`` (``integrateStateVelocities``), ``tools/utils.hpp``
(``savitskyGolayFilter``); the lag: :func:`.velocity_lag.lag_segment` (issue 13's model).
Each rollout writes, per sample b, the clipped controls ``cv[b]`` (T, 2) and the summary
``summ[b]`` = (x_T [m], y_T [m], yaw_T [rad], mean_t |p_t - goal| [m] (0 unless
``goal_on``: the goal critic is on this call), then the strided
points (x, y, yaw) at t = 0, s, 2 s, ... with s = ``trajectory_point_step``).
"""
from __future__ import annotations

import math

from diffbot_interception.core._jit import JIT_OPTIONS, kernel, numba
from diffbot_interception.core.followers.mppi_params import (
    A_HIST,
    A_SENT,
    AL_STEP,
    AX_MAX,
    AX_MIN,
    AZ_MAX,
    MODEL_DELAY,
    MODEL_DT,
    MODEL_TAU_V,
    MODEL_TAU_W,
    S_STRIDED,
    SENT_LEN,
)
from diffbot_interception.core.velocity_lag import lag_segment

NAN = math.nan
#: Savitzky-Golay quadratic 9-point coefficients (times 231), Nav2's ``savitskyGolayFilter``
SG = (-21.0, 14.0, 39.0, 54.0, 59.0, 54.0, 39.0, 14.0, -21.0)


def _njit(fn):
    return numba.njit(**JIT_OPTIONS)(fn) if numba is not None else fn


@kernel
def clip_to_accel(c, last, lo, hi):
    """Nav2's acceleration clip of a command c after the velocity last (lo < 0 < hi [unit])."""
    if last > 0.0:
        return min(max(c, last + lo), last + hi)
    return min(max(c, last - hi), last - lo)


@_njit
def rollout_nav2(x, y, th, v0, w0, gx, gy, goal_on, seq, noise, cv, summ, mp):
    """Nav2's DiffDrive rollout of every sample (velocity = the clipped command, one step late)."""
    nb, nt = noise.shape[0], noise.shape[1]
    dt = mp[MODEL_DT]
    lo, hi, dw = dt * mp[AX_MIN], dt * mp[AX_MAX], dt * mp[AZ_MAX]
    step = int(mp[AL_STEP])
    for b in range(nb):
        px, py, yaw = x, y, th
        vl, wl = v0, w0
        gsum = 0.0
        for t in range(nt):
            if t > 0:
                vl = clip_to_accel(seq[t - 1, 0] + noise[b, t - 1, 0], vl, lo, hi)
                wl = min(max(seq[t - 1, 1] + noise[b, t - 1, 1], wl - dw), wl + dw)
                cv[b, t - 1, 0], cv[b, t - 1, 1] = vl, wl
            px += dt * vl * math.cos(yaw)
            py += dt * vl * math.sin(yaw)
            yaw += dt * wl
            if goal_on:  # only the goal critic needs it
                gsum += math.hypot(px - gx, py - gy)
            j = S_STRIDED + 3 * (t // step)
            if t % step == 0 and j + 2 < summ.shape[1]:  # (a narrower summ: ends only)
                summ[b, j], summ[b, j + 1], summ[b, j + 2] = px, py, yaw
        cv[b, nt - 1, 0] = seq[nt - 1, 0] + noise[b, nt - 1, 0]  # never clipped in Nav2
        cv[b, nt - 1, 1] = seq[nt - 1, 1] + noise[b, nt - 1, 1]
        summ[b, 0], summ[b, 1], summ[b, 2], summ[b, 3] = px, py, yaw, gsum / nt


@kernel
def delayed_source(t, dt, delay, period):
    """Where the command in force at plant-input time t dt - delay comes from: m >= 0 is the
    sample's own step m, -(k + 1) the k-th command sent before (sent[k] went out at
    -(k + 1) period)."""
    s = t * dt - delay
    if s >= 0.0:
        return int(s / dt + 1e-9)
    return -(min(max(int(math.ceil(-s / period - 1e-9)) - 1, 0), SENT_LEN - 1) + 1)


@_njit
def rollout_lag(x, y, th, v0, w0, period, gx, gy, goal_on, seq, noise, cv, summ, aux, mp):
    """Rollout with the identified lag: V_{t+1} = V_t + g (c(t dt - delay) - V_t), where
    g = lag_segment(0, 1, tau, NaN, dt) is the model's step response after dt (the model
    without rate limit is linear, so this is :func:`.velocity_lag.lag_segment` itself).
    No allocation (callable from loops compiled without numba's runtime)."""
    nb, nt = noise.shape[0], noise.shape[1]
    dt, delay = mp[MODEL_DT], mp[MODEL_DELAY]
    gv = lag_segment(0.0, 1.0, mp[MODEL_TAU_V], NAN, dt)
    gw = lag_segment(0.0, 1.0, mp[MODEL_TAU_W], NAN, dt)
    lo, hi, dw = dt * mp[AX_MIN], dt * mp[AX_MAX], dt * mp[AZ_MAX]
    step = int(mp[AL_STEP])
    for b in range(nb):
        vl, wl = aux[A_SENT], aux[A_SENT + 1]  # commands clipped against the last sent one
        for t in range(nt):
            vl = clip_to_accel(seq[t, 0] + noise[b, t, 0], vl, lo, hi)
            wl = min(max(seq[t, 1] + noise[b, t, 1], wl - dw), wl + dw)
            cv[b, t, 0], cv[b, t, 1] = vl, wl
        px, py, yaw, vv, ww = x, y, th, v0, w0
        gsum = 0.0
        for t in range(nt):
            m = min(delayed_source(t, dt, delay, period), nt - 1)
            if m >= 0:
                rv, rw = cv[b, m, 0], cv[b, m, 1]
            else:
                rv, rw = aux[A_SENT - 2 * m - 2], aux[A_SENT - 2 * m - 1]
            vn = vv + gv * (rv - vv)
            wn = ww + gw * (rw - ww)
            wm = 0.5 * (ww + wn)
            ym = yaw + 0.5 * dt * wm
            px += dt * 0.5 * (vv + vn) * math.cos(ym)
            py += dt * 0.5 * (vv + vn) * math.sin(ym)
            yaw += dt * wm
            vv, ww = vn, wn
            if goal_on:  # only the goal critic needs it
                gsum += math.hypot(px - gx, py - gy)
            j = S_STRIDED + 3 * (t // step)
            if t % step == 0 and j + 2 < summ.shape[1]:  # (a narrower summ: ends only)
                summ[b, j], summ[b, j + 1], summ[b, j + 2] = px, py, yaw
        summ[b, 0], summ[b, 1], summ[b, 2], summ[b, 3] = px, py, yaw, gsum / nt


@_njit
def savitzky_golay(seq, aux, k, tmp):
    """Nav2's ``savitskyGolayFilter`` of seq (T, 2) in place (T - 1 >= 20), the history in
    aux[A_HIST:] (4 x (v, w), oldest first) updated with seq[k]; tmp: any (>= 1, >= T, 2)
    scratch, of which tmp[0] is used."""
    n = seq.shape[0] - 1
    if n < 20:
        return
    init = tmp[0]
    for t in range(n + 1):
        init[t, 0], init[t, 1] = seq[t, 0], seq[t, 1]
    for c in range(2):
        p0, p1, p2, p3 = aux[A_HIST + c], aux[A_HIST + 2 + c], aux[A_HIST + 4 + c], aux[A_HIST + 6 + c]
        p4, p5, p6, p7, p8 = init[0, c], init[1, c], init[2, c], init[3, c], init[4, c]
        for idx in range(n):
            seq[idx, c] = (SG[0] * p0 + SG[1] * p1 + SG[2] * p2 + SG[3] * p3 + SG[4] * p4
                           + SG[5] * p5 + SG[6] * p6 + SG[7] * p7 + SG[8] * p8) / 231.0
            p0, p1, p2, p3, p4, p5, p6, p7 = p1, p2, p3, p4, p5, p6, p7, p8
            p8 = init[idx + 5, c] if idx + 5 < n else init[n, c]
    for j in range(6):
        aux[A_HIST + j] = aux[A_HIST + 2 + j]
    aux[A_HIST + 6], aux[A_HIST + 7] = seq[k, 0], seq[k, 1]

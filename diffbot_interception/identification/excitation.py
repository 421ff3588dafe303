"""Excitation for identifying the velocity loop: the check a bag must pass, and a profile.

The profile drives, in order: a quiet lead-in, steps in v (+A, 0, -A, 0 at half and full
v_max), steps in omega likewise, a chirp in v followed by its negative, a chirp in omega
followed by its negative, and zero to the end.  v and omega are never both non-zero, the
forward and backward steps (and each chirp and its negative) have equal integrals, and
the heading returns after each omega block: a unicycle following the commands ends
where and as it started, and a robot whose loop lags them ends near there.

Reference: issue 13 (excitation mode, refusing too little excitation).
"""
from __future__ import annotations

import math

import numpy as np

MIN_DURATION = 10.0  # [s] shortest record (and profile) that identifies both channels
#: [s] shortest profile: its record loses a little at the start (the recorder subscribing)
#: and the end, and must still span MIN_DURATION for identify
PROFILE_MIN_DURATION = MIN_DURATION + 2.0
V_STEP_MIN = 0.1  # [m/s] smallest excursion of the v command that identifies the v loop
W_STEP_MIN = 0.3  # [rad/s] likewise for omega
LEAD, TAIL = 0.5, 1.0  # [s] zero command before the first step and at least at the end
HOLD_MAX = 1.5  # [s] longest step hold (bounds how far one step drives)
STEP_SHARE = 0.3  # share of the time between lead-in and tail given to each channel's steps
STEP_LEVELS = (0.5, 1.0)  # step amplitudes, as fractions of v_max / w_max
CHIRP_LEVEL = 0.5  # chirp amplitude, as a fraction of v_max / w_max
CHIRP_F0, CHIRP_F1 = 0.2, 3.0  # [Hz] chirp sweep (f1 capped at 1 / (10 dt))
TAPER = 0.1  # fraction of each chirp faded in and out


def excitation_ok(t, u_v, u_w, v_step: float = V_STEP_MIN, w_step: float = W_STEP_MIN,
                  min_duration: float = MIN_DURATION):
    """Whether commands excite both channels enough to identify the velocity loop.

    Parameters
    ----------
    t : array_like, shape (n,)
        Command times [s], non-decreasing.
    u_v, u_w : array_like, shape (n,)
        Commanded v [m/s] and omega [rad/s].
    v_step, w_step : float
        Smallest peak-to-peak excursion of each command [m/s], [rad/s].
    min_duration : float
        Shortest time span of the commands [s].

    Returns
    -------
    (ok, reason) : (bool, str)
        reason is empty when ok, else one line saying what is missing and what to drive.
    """
    t, u_v, u_w = (np.asarray(a, dtype=np.float64) for a in (t, u_v, u_w))
    if t.ndim != 1 or u_v.shape != t.shape or u_w.shape != t.shape:
        raise ValueError(f'excitation_ok: t, u_v and u_w must have the same shape (n,); got '
                         f'{t.shape}, {u_v.shape}, {u_w.shape}')
    todo = (f'drive steps in v of at least {v_step:g} m/s and in omega of at least '
            f'{w_step:g} rad/s for at least {min_duration:g} s (the excitation mode does)')
    if t.size < 2:
        return False, f'too little excitation: {t.size} command(s); {todo}'
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(u_v)) and np.all(np.isfinite(u_w))):
        return False, f'the commands hold non-finite values; {todo}'
    span = float(t[-1] - t[0])
    if span < min_duration:
        return False, f'too little excitation: the commands span only {span:.3g} s; {todo}'
    dv, dw = float(np.ptp(u_v)), float(np.ptp(u_w))
    missing = [f'{name} varies by only {d:.3g} {unit}' for name, d, lim, unit in
               (('v', dv, v_step, 'm/s'), ('omega', dw, w_step, 'rad/s')) if d < lim]
    if missing:
        what = 'constant commands only' if dv == 0.0 and dw == 0.0 else ' and '.join(missing)
        return False, f'too little excitation: {what}; {todo}'
    return True, ''


def _steps(level: float, hold: int, reps: int) -> np.ndarray:
    """+A, 0, -A, 0 (hold samples each) for A in level * STEP_LEVELS, repeated reps times."""
    one = [np.repeat([a, 0.0, -a, 0.0], hold) for a in (level * s for s in STEP_LEVELS)]
    return np.tile(np.concatenate(one), reps)


def _chirp(level: float, n: int, dt: float) -> np.ndarray:
    """A tapered linear chirp of n samples from CHIRP_F0 to CHIRP_F1, then its negative."""
    tau = dt * np.arange(n)
    span = max(dt * n, dt)
    f1 = min(CHIRP_F1, 0.1 / dt)
    phase = 2.0 * math.pi * (CHIRP_F0 * tau + 0.5 * (f1 - CHIRP_F0) * tau ** 2 / span)
    ramp = np.clip(np.minimum(tau, span - dt - tau) / (TAPER * span), 0.0, 1.0)
    half = CHIRP_LEVEL * level * np.sin(0.5 * math.pi * ramp) ** 2 * np.sin(phase)
    return np.concatenate([half, -half])


def _check_profile_args(duration, v_max, w_max, dt):
    for name, value, lo, hi in (('duration', duration, MIN_DURATION, 1e5),
                                ('v_max', v_max, 0.0, 1e3), ('w_max', w_max, 0.0, 1e3),
                                ('dt', dt, 0.0, 0.1)):
        value = float(value)
        inside = lo < value <= hi if lo == 0.0 else lo <= value <= hi
        if not (math.isfinite(value) and inside):
            allowed = f'({lo:g}, {hi:g}]' if lo == 0.0 else f'[{lo:g}, {hi:g}]'
            raise ValueError(f'excitation_profile: {name} = {value!r} is out of range; '
                             f'allowed {allowed}')


def excitation_profile(duration: float, v_max: float, w_max: float, dt: float):
    """A safe identification sequence of steps and chirps in v and omega.

    Parameters
    ----------
    duration : float
        Length [s], >= MIN_DURATION; the profile has round(duration / dt) + 1 samples.
    v_max, w_max : float
        Largest |v| [m/s] and |omega| [rad/s] commanded, > 0.
    dt : float
        Command period [s], in (0, 0.1].

    Returns
    -------
    t, v, w : ndarray, each shape (n,)
        Times [s] from 0, commands [m/s] and [rad/s]; |v| <= v_max, |w| <= w_max, zero
        for the first LEAD and the last TAIL seconds.  A step forward drives at most
        v_max * HOLD_MAX [m] from the start.
    """
    _check_profile_args(duration, v_max, w_max, dt)
    n = int(round(duration / dt)) + 1
    lead, tail = int(round(LEAD / dt)), int(round(TAIL / dt))
    room = n - lead - tail
    steps_room = int(STEP_SHARE * room)  # samples of steps per channel
    reps = max(1, math.ceil(steps_room * dt / (8 * HOLD_MAX)))
    hold = max(1, steps_room // (8 * reps))
    n_chirp = (room - 2 * 8 * hold * reps) // 4  # each chirp and its negative, per channel
    v_parts = [np.zeros(lead), _steps(v_max, hold, reps), np.zeros(8 * hold * reps),
               _chirp(v_max, n_chirp, dt), np.zeros(2 * n_chirp)]
    w_parts = [np.zeros(lead), np.zeros(8 * hold * reps), _steps(w_max, hold, reps),
               np.zeros(2 * n_chirp), _chirp(w_max, n_chirp, dt)]
    v, w = (np.concatenate(p) for p in (v_parts, w_parts))
    v, w = (np.concatenate([a, np.zeros(n - a.size)]) for a in (v, w))
    return dt * np.arange(n), v, w


def recorded_profile(duration: float, v_max: float, w_max: float, dt: float):
    """:func:`excitation_profile` for a run that is recorded for identify: ``duration`` [s]
    at least PROFILE_MIN_DURATION, since the bag misses a little of each end and must still
    span MIN_DURATION.  ValueError names the bad argument and its range."""
    duration = float(duration)
    if not (math.isfinite(duration) and PROFILE_MIN_DURATION <= duration <= 1e5):
        raise ValueError(f'excitation_profile: duration = {duration!r} is out of range; allowed '
                         f'[{PROFILE_MIN_DURATION:g}, 100000] (identify needs '
                         f'{MIN_DURATION:g} s of recorded commands)')
    return excitation_profile(duration, v_max, w_max, dt)

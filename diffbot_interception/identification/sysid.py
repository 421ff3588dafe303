"""Identify a robot's velocity loop from a recording of /cmd_vel and /odom.

:func:`identify` takes the commands and the odometry as plain arrays (any bag reader
gives them), refuses too little excitation (:class:`InsufficientExcitation`), measures
the odometry as a sensor and fits, per channel (v, omega), the model of
:mod:`.velocity_lag`: delay, velocity saturation, rate-limited first-order lag.
:func:`identification_params` turns the result into dotted parameter names for a
params file (``plant.model: velocity_lag`` and the fitted values).

The commands are held between their own time stamps and the odometry is compared at its
own, on the union of both time grids, so neither is resampled (resampling the command
onto the odometry grid would add up to one odometry period of apparent delay).

This module gathers the identification's public names: the model
(:func:`simulate_lag`), the fit (:func:`fit_channel`, :class:`ChannelFit`), the sensor
(:func:`odometry_stats`) and the excitation (:func:`excitation_ok`,
:func:`excitation_profile`) live in their own modules.

Reference: issue 13 (``diffbot identify BAG``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from diffbot_interception.core.odometry import NOISE_HALF, OdometryStats, local_poly, noise_std, odometry_stats
from diffbot_interception.core.velocity_lag import simulate_lag
from diffbot_interception.identification.excitation import V_STEP_MIN, W_STEP_MIN, excitation_ok, excitation_profile
from diffbot_interception.identification.lagfit import MAX_DELAY, ChannelFit
from diffbot_interception.identification.lagselect import fit_channel
from diffbot_interception.identification.skidfit import fit_skid

__all__ = ['ChannelFit', 'Identification', 'InsufficientExcitation', 'excitation_ok',
           'excitation_profile', 'fit_channel', 'identification_params', 'identify',
           'odometry_stats', 'simulate_lag']

CHANNELS = (('v', 'm/s', 'm/s^2'), ('omega', 'rad/s', 'rad/s^2'))
RESPONSE_MIN = 0.2  # the odometry must move by this fraction of the least excursion needed
NOISE_MOVES = 6.0  # ... and by this many times its own noise std
MIN_ODOM_SAMPLES = 50  # odometry samples needed inside the commanded window
GAP_WARN = 0.5  # [s] command pauses longer than this after motion are pointed out
R2_WARN = 0.9  # below this R^2 the first-order lag is said to explain the channel poorly


class InsufficientExcitation(ValueError):
    """The recording cannot identify the velocity loop; the message says what to drive."""


@dataclass(frozen=True, eq=False)
class Identification:
    """The identified velocity loop of one robot.

    Attributes
    ----------
    v, w : ChannelFit
        Fits of the linear [m/s] and angular [rad/s] channel.
    odometry : OdometryStats
        Rate, jitter and noise of the odometry (inside the fitted window).
    warnings : tuple of str
        One line each: poor fits, limits not seen, velocities taken from the pose, ...
    velocity_source : tuple of str
        ('twist' or 'pose') for v and omega: where the measured velocities came from.
    t0 : float
        Time origin [s]: the first command's time stamp; ``t`` counts from it.
    t : ndarray, shape (n,)
        The fitted time grid [s] since t0: command and odometry times together.
    u : ndarray, shape (n, 2)
        Commands (v [m/s], omega [rad/s]) in force from each time on.
    y : ndarray, shape (n, 2)
        Measured (v, omega); NaN at command-only times.
    skid : SkidFit or None
        The coupled skid-steer candidate (:mod:`.skidfit`); when ``skid.chosen`` it is the
        model (plant.model skid_lag) instead of the per-channel fits.
    """

    v: ChannelFit
    w: ChannelFit
    odometry: OdometryStats
    warnings: tuple
    velocity_source: tuple
    t0: float
    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    skid: Any = None

    @property
    def coupled(self) -> bool:
        """Whether the skid-steer model was chosen (plant.model skid_lag)."""
        return self.skid is not None and self.skid.chosen

    def model_response(self) -> np.ndarray:
        """The fitted model's (v, omega) on ``t``, shape (n, 2), by :func:`simulate_lag`
        (or the chosen skid model's, core.skid_lag)."""
        if self.coupled:
            return self.skid.response(self.t, self.u)
        return np.column_stack([
            simulate_lag(self.t, f.k * self.u[:, c], f.tau, f.delay, f.u_max, f.a_max, f.y0)
            for c, f in enumerate((self.v, self.w))])

    def candidate_responses(self, c: int) -> list:
        """[(model, held-out R^2, response on ``t``)] of every structure tried on channel c."""
        f = (self.v, self.w)[c]
        out = [(kind, r2, simulate_lag(self.t, k * self.u[:, c], tau, delay, u_max, a_max, f.y0))
               for kind, (tau, delay, u_max, a_max, k), r2 in f.candidates]
        if self.skid is not None:  # the coupled candidate (skidfit) as 'skid_lag'
            out.append(('skid_lag', self.skid.r2_holdout[c], self.skid.response(self.t, self.u)[:, c]))
        return out


def _array(name: str, a, n=None, optional=False):
    """A finite float array of shape (n,), or a one-line ValueError naming ``name``."""
    if a is None and optional:
        return None
    try:
        a = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f'identify: {name} must be an array of numbers') from None
    if a.ndim != 1 or (n is not None and a.size != n):
        want = f'({n},)' if n is not None else '(n,)'
        raise ValueError(f'identify: {name} must have shape {want}; got {a.shape}')
    if not np.all(np.isfinite(a)):
        raise ValueError(f'identify: {name} holds {np.count_nonzero(~np.isfinite(a))} '
                         'non-finite values')
    return a


def _in_time_order(t, arrays, name, warnings, unique=False):
    """Sort samples by time (stable), dropping repeated times if ``unique``."""
    order = np.argsort(t, kind='stable')
    if np.any(order != np.arange(t.size)):
        warnings.append(f'{name} samples were out of time order; sorted')
    t, arrays = t[order], [None if a is None else a[order] for a in arrays]
    if unique:
        keep = np.concatenate([[True], np.diff(t) > 0.0])
        if not keep.all():
            warnings.append(f'{np.count_nonzero(~keep)} {name} samples repeat an earlier '
                            'time stamp; dropped')
            t, arrays = t[keep], [None if a is None else a[keep] for a in arrays]
    return t, arrays


def _with_timeout(t, v, w, timeout, warnings):
    """Commands as the driver applies them: zero from ``timeout`` [s] after each one on
    until the next (a driver's cmd_vel timeout); None holds every command until the next."""
    gap = np.diff(t)
    moving = (v[:-1] != 0.0) | (w[:-1] != 0.0)
    if timeout is None:
        paused = (gap > GAP_WARN) & moving
        if np.any(paused):
            warnings.append(f'/cmd_vel pauses for up to {gap[paused].max():.3g} s after '
                            'non-zero commands, which are taken as held; if the driver stops on '
                            'a command timeout, pass it (cmd_timeout)')
        return t, v, w
    if not (math.isfinite(timeout) and timeout > 0.0):
        raise ValueError(f'identify: cmd_timeout = {timeout!r} is out of range; allowed > 0')
    late = np.flatnonzero((gap > timeout) & moving)
    at = late + 1  # a zero command right after each late one
    return np.insert(t, at, t[late] + timeout), np.insert(v, at, 0.0), np.insert(w, at, 0.0)


def _measured(given, from_pose, name, warnings):
    """The odometry twist if it carries anything, else the pose-derived velocity."""
    if given is not None and np.any(given != 0.0):
        return given, 'twist'
    warnings.append(f'/odom twist of {name} is absent or zero: {name} is differentiated '
                    'from the pose (smoothed over 5 samples, which lengthens tau slightly)')
    return from_pose, 'pose'


def _check_response(cmd, meas, t_odom, name, unit, least):
    """Refuse a channel whose robot did not move: its smoothed odometry varies by less than
    RESPONSE_MIN x ``least`` (the smallest excursion that identifies it) or NOISE_MOVES
    times its noise.  A robot moving
    far less than commanded (a saturation, a gain) is fitted, not refused."""
    smooth, _ = local_poly(t_odom, meas, NOISE_HALF, 2)
    moved, asked = float(np.ptp(smooth)), float(np.ptp(cmd))
    if moved < max(RESPONSE_MIN * min(least, asked), NOISE_MOVES * noise_std(t_odom, meas)):
        raise InsufficientExcitation(
            f'no motion: the odometry {name} varies by only {moved:.3g} {unit} while its '
            f'command varies by {asked:.3g} {unit}; is the driver enabled, and are the '
            'command and odometry topics the same robot\'s?')


def _notes(fits, stats, warnings):
    for (name, unit, rate_unit), f in zip(CHANNELS, fits):
        if min(f.r2, f.r2_holdout) < R2_WARN:
            warnings.append(f'{name}: R^2 = {f.r2:.3f} (held-out {f.r2_holdout:.3f}) < '
                            f'{R2_WARN}: a first-order lag explains this channel poorly, or '
                            f'its measurement is noisy (residual RMS {f.rms:.3g} {unit}, noise '
                            f'about {f.noise:.3g})')
        if f.delay >= MAX_DELAY - 0.5 * stats.period:
            warnings.append(f'{name}: the delay reached the search limit {MAX_DELAY} s')
        if math.isnan(f.u_max):
            warnings.append(f'{name}: no velocity saturation seen up to {f.y_peak:.3g} {unit}')
        if math.isnan(f.a_max):
            warnings.append(f'{name}: no rate saturation seen up to {f.rate_peak:.3g} '
                            f'{rate_unit}')
        if f.tau < stats.period:
            warnings.append(f'{name}: tau = {f.tau:.3g} s is shorter than the odometry period '
                            f'{stats.period:.3g} s: it is poorly resolved')
    if stats.jitter > 0.2 * stats.period:
        warnings.append(f'odometry jitter {stats.jitter:.3g} s exceeds 20 % of its period')


def identify(t_cmd, v_cmd, w_cmd, t_odom, x, y, theta, v_odom=None, w_odom=None,
             cmd_timeout=None) -> Identification:
    """Fit the velocity loop (v and omega) of a robot from its commands and odometry.

    Parameters
    ----------
    t_cmd : array_like, shape (m,)
        Command times [s] (receive or header stamps, on the odometry's clock).
    v_cmd, w_cmd : array_like, shape (m,)
        Commanded v [m/s] and omega [rad/s].
    t_odom : array_like, shape (n,)
        Odometry times [s].
    x, y, theta : array_like, shape (n,)
        Odometry pose [m], [m], [rad].
    v_odom, w_odom : array_like, shape (n,), optional
        Odometry twist [m/s], [rad/s] (body frame); absent or all zero: from the pose.
    cmd_timeout : float, optional
        The driver's command timeout [s]: a command older than this counts as zero (as
        diff_drive_controller's cmd_vel_timeout and our plant's ros.cmd_vel_timeout do).
        None: every command holds until the next.

    Returns
    -------
    Identification

    Raises
    ------
    InsufficientExcitation
        Too short, constant commands, no odometry while commanding, or no motion.
    ValueError
        Malformed input (shape, non-finite values), naming the array.
    """
    t_cmd = _array('t_cmd', t_cmd)
    v_cmd, w_cmd = (_array(k, a, t_cmd.size) for k, a in (('v_cmd', v_cmd), ('w_cmd', w_cmd)))
    t_odom = _array('t_odom', t_odom)
    odom = [_array(k, a, t_odom.size, optional=k in ('v_odom', 'w_odom')) for k, a in
            (('x', x), ('y', y), ('theta', theta), ('v_odom', v_odom), ('w_odom', w_odom))]
    warnings = []
    t_cmd, (v_cmd, w_cmd) = _in_time_order(t_cmd, [v_cmd, w_cmd], '/cmd_vel', warnings)
    t_odom, odom = _in_time_order(t_odom, odom, '/odom', warnings, unique=True)
    ok, reason = excitation_ok(t_cmd, v_cmd, w_cmd)
    if not ok:
        raise InsufficientExcitation(reason)
    t_cmd, v_cmd, w_cmd = _with_timeout(t_cmd, v_cmd, w_cmd, cmd_timeout, warnings)
    t0 = float(t_cmd[0])  # epoch stamps (~1.7e9 s) would cost the fit 7 digits
    t_cmd, t_odom = t_cmd - t0, t_odom - t0
    end = t_cmd[-1] + float(np.median(np.diff(t_cmd)))
    inside = (t_odom >= t_cmd[0]) & (t_odom <= end)
    if np.count_nonzero(inside) < MIN_ODOM_SAMPLES:
        raise InsufficientExcitation(
            f'only {np.count_nonzero(inside)} /odom samples while commands were sent; '
            'record /odom and /cmd_vel together')
    t_o = t_odom[inside]
    xo, yo, tho, vo, wo = (None if a is None else a[inside] for a in odom)
    stats = odometry_stats(t_o, xo, yo, tho)
    (v_meas, v_src), (w_meas, w_src) = (
        _measured(given, pose, name, warnings)
        for given, pose, name in ((vo, stats.v, 'v'), (wo, stats.w, 'omega')))
    for (name, unit, _), cmd, meas, least in zip(CHANNELS, (v_cmd, w_cmd), (v_meas, w_meas),
                                                 (V_STEP_MIN, W_STEP_MIN)):
        _check_response(cmd, meas, t_o, name, unit, least)
    grid = np.union1d(t_cmd, t_o)
    u = np.column_stack([v_cmd, w_cmd])[np.searchsorted(t_cmd, grid, side='right') - 1]
    meas = np.full((grid.size, 2), np.nan)
    meas[np.searchsorted(grid, t_o)] = np.column_stack([v_meas, w_meas])
    fits = tuple(fit_channel(grid, u[:, c], meas[:, c]) for c in range(2))
    _notes(fits, stats, warnings)
    return Identification(v=fits[0], w=fits[1], odometry=stats, warnings=tuple(warnings),
                          velocity_source=(v_src, w_src), t0=t0, t=grid, u=u, y=meas,
                          skid=fit_skid(grid, u, meas, fits))


#: The steady-error term identify turns on (core.steady_error; the values its +-50 % gain-error
#: tests use): the model is fitted on short steps, and a real base's steady turn may differ
#: from it (the skid-steer stand-in turns at 0.47 x its command on a circle where the model,
#: fitted at 0.38, predicts a tuned path error of 0.5 mm; measured 6.3 mm without the term)
STEADY_ERROR = {'controller.ki_v': 2.0, 'controller.ki_w': 4.0}


def _skid_params(p, v, w, margin) -> dict:
    """The skid model's plant.* (core.skid_lag) and the omega gain compensation and limits
    at its steady-turn gain k_w + k_slip."""
    steady = p['k_w'] + p['k_s']
    return {'plant.model': 'skid_lag', 'plant.k_v': p['k_v'], 'plant.k_w': p['k_w'],
            'plant.k_vw': p['k_vw'], 'plant.k_wv': p['k_wv'], 'plant.k_slip': p['k_s'],
            'plant.tau_slip': p['tau_s'], 'plant.tau_v': p['tau_v'], 'plant.tau_w': p['tau_w'],
            'plant.delay': p['delay'], 'limits.gain_v': p['k_v'], 'limits.gain_w': steady,
            'limits.v_max': margin * v.y_peak / p['k_v'], 'limits.w_max': margin * w.y_peak / steady,
            'limits.a_max': margin * v.rate_peak / p['k_v'],
            'limits.alpha_max': margin * w.rate_peak / steady}


def identification_params(ident: Identification, margin: float = 0.9,
                          dt_plant: float = 1e-3) -> dict:
    """Dotted parameter names and values for a params file of the identified robot.

    ``plant.*`` hold the fitted model (static gains ``k_v``/``k_w``; saturations NaN
    where not seen, in achieved units); ``plant.delay``
    is the larger of the two channels' delays (one /cmd_vel message carries both);
    ``scenario.dt_control`` is the odometry period rounded to a whole multiple of
    ``dt_plant`` [s]; ``limits.*`` are in command space (what the driver receives):
    ``margin`` times the fitted saturation, or, where none was seen, times the largest
    value the robot was seen to reach (the tested range), both achieved values, divided by
    the channel's static gain (the command that achieves them; the acceleration limits too),
    and ``limits.gain_v``/``gain_w`` compensate the gains (commands divided by them);
    ``sensing.noise_xy`` [m] and ``sensing.noise_theta`` [rad] are the odometry noise;
    ``controller.ki_v``/``ki_w`` turn the steady-error term on (:data:`STEADY_ERROR`).
    """
    margin, dt_plant = float(margin), float(dt_plant)
    if not 0.0 < margin <= 1.0:
        raise ValueError(f'identification_params: margin = {margin!r} is out of range; '
                         'allowed (0, 1]')
    if not (math.isfinite(dt_plant) and dt_plant > 0.0):
        raise ValueError(f'identification_params: dt_plant = {dt_plant!r} must be > 0')
    v, w = ident.v, ident.w
    steps = max(1, round(ident.odometry.period / dt_plant))

    def limit(fitted, seen, k):
        return margin * (seen if math.isnan(fitted) else fitted) / k

    params = {
        'plant.model': 'velocity_lag', 'plant.tau_v': v.tau, 'plant.tau_w': w.tau,
        'plant.k_v': v.k, 'plant.k_w': w.k, 'limits.gain_v': v.k, 'limits.gain_w': w.k,
        'plant.delay': max(v.delay, w.delay), 'plant.v_max': v.u_max, 'plant.w_max': w.u_max,
        'plant.a_max': v.a_max, 'plant.alpha_max': w.a_max,
        'scenario.dt_control': round(steps * dt_plant, 12),
        'limits.v_max': limit(v.u_max, v.y_peak, v.k), 'limits.w_max': limit(w.u_max, w.y_peak, w.k),
        'limits.a_max': limit(v.a_max, v.rate_peak, v.k),
        'limits.alpha_max': limit(w.a_max, w.rate_peak, w.k),
        'sensing.noise_xy': ident.odometry.noise_xy,
        'sensing.noise_theta': ident.odometry.noise_theta, **STEADY_ERROR}
    if ident.coupled:
        params.update(_skid_params(ident.skid.params, v, w, margin))
    return {key: x if isinstance(x, str) else float(x) for key, x in params.items()}

"""Choose and fit one channel's velocity-loop structure on held-out data (issue 22 item 2).

:mod:`.lagfit` fits one structure of the model (:mod:`.velocity_lag`): the delayed lag with
or without a static gain k, a velocity saturation and a rate saturation.  Here every
structure of KINDS is fitted on the record without every HOLD_EVERY-th block of HOLD_BLOCK
seconds and scored on those blocks (held-out R^2, the model simulated from the commands
alone over the whole record); the lowest held-out error wins, each gain or limit costing
LIMIT_GAIN, and a part is kept only if it visibly acts; the chosen structure is then
refitted on the whole record.

Reference: issue 22; L. Ljung, "System Identification", 2nd ed., section 16.4 (model
validation on fresh data, cross-validation).
"""
from __future__ import annotations

import math

import numpy as np

from diffbot_interception.identification.lagfit import (
    LIMIT_GAIN,
    MAX_DELAY,
    VEL_DEGREE,
    VEL_HALF,
    Y0_SAMPLES,
    ChannelFit,
    _binds,
    _check,
    _delay_grid,
    _fit_kind,
    _Problem,
    _start,
    local_poly,
    noise_std,
)

__all__ = ['KINDS', 'fit_channel', 'holdout_mask', 'model_label']

HOLD_BLOCK, HOLD_EVERY = 1.0, 3  # [s], -: every third second is held out for the selection
KINDS = ('', 'u', 'a', 'ua', 'k', 'ku', 'ka', 'kua')  # the structures tried (see _params)
PART_NAMES = {'k': 'gain', 'u': 'saturation', 'a': 'rate limit'}
PART_SLOT = {'u': 2, 'a': 3, 'k': 4}  # where each part sits in (tau, delay, u_max, a_max, k)


def model_label(kind: str) -> str:
    """Readable name of a structure ('kua' -> 'lag + gain + saturation + rate limit'; the
    coupled candidate of :mod:`.skidfit` is 'skid_lag')."""
    if kind == 'skid_lag':
        return 'coupled skid-steer (skid_lag)'
    return ' + '.join(['lag'] + [PART_NAMES[c] for c in kind])


def holdout_mask(t) -> np.ndarray:
    """True on the held-out samples: every HOLD_EVERY-th block of HOLD_BLOCK seconds."""
    block = np.floor((t - t[0]) / HOLD_BLOCK).astype(np.int64)
    return block % HOLD_EVERY == HOLD_EVERY - 1


def _candidates(prob, dt, max_delay, grid_delay, y_peak, rate_peak):
    """{kind: params} of every structure of KINDS fitted on ``prob``."""
    out = {}
    for gain in ('', 'k'):
        tau0, delay0, k0 = _delay_grid(prob, dt, grid_delay, gain == 'k')
        base, _ = _fit_kind(prob, gain, (tau0, delay0, math.nan, math.nan, k0), dt, max_delay)
        out[gain] = base
        for lim in ('u', 'a', 'ua'):
            start = _start(prob, gain + lim, base, y_peak, rate_peak)
            out[gain + lim] = _fit_kind(prob, gain + lim, start, dt, max_delay)[0]
    return out


def _select(full, test, fits, y_peak):
    """(kind, reason, candidates): the lowest held-out error, each part costing LIMIT_GAIN,
    among the structures whose every part visibly acts (:func:`_binds`)."""
    sst = float(np.sum((test.y - test.y.mean()) ** 2)) or math.inf
    r2 = {kind: 1.0 - test.sse(*p) / sst for kind, p in fits.items()}
    ranked = sorted(fits, key=lambda kd: (1.0 - r2[kd]) * (1.0 + LIMIT_GAIN) ** len(kd))
    chosen = ''
    for kind in ranked:
        if all(_binds(full, fits[kind], PART_SLOT[c], y_peak) for c in kind):
            chosen = kind
            break
    without = [f'without the {PART_NAMES[c]} {r2[chosen.replace(c, "")]:.3f}' for c in chosen]
    reason = (f'{model_label(chosen)}: held-out R^2 {r2[chosen]:.3f} (one {HOLD_BLOCK:g} s block in '
              f'{HOLD_EVERY} held out, fitted on the rest), the best of {len(fits)} '
              'structures' + (f'; {", ".join(without)}' if without else
                              '; no gain or limit lowers the held-out error enough'))
    return chosen, reason, tuple((kd, fits[kd], r2[kd]) for kd in ranked)


def fit_channel(t, u, y, max_delay: float = MAX_DELAY) -> ChannelFit:
    """Fit delay, time constant, static gain and saturations of one channel.

    Every structure of KINDS is fitted on the record without its held-out blocks
    (:func:`holdout_mask`) and scored on them; the chosen one is refitted on the whole.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s], non-decreasing: command times, measurement times or both.
    u : array_like, shape (n,)
        Command in force from each sample time on [unit].
    y : array_like, shape (n,)
        Measured output [unit]; NaN where only the command was sampled.
    max_delay : float
        Longest delay searched [s].

    Returns
    -------
    ChannelFit
    """
    t, u, y = _check(t, u, y)
    if not (math.isfinite(max_delay) and max_delay >= 0.0):
        raise ValueError(f'fit_channel: max_delay = {max_delay!r} is out of range; allowed >= 0')
    m = np.isfinite(y)
    tm, ym = t[m], y[m]
    dt = float(np.median(np.diff(tm)))
    ys, _ = local_poly(tm, ym, VEL_HALF, VEL_DEGREE)
    dys, _ = local_poly(tm, ym, VEL_HALF, VEL_DEGREE, deriv=1)
    y0 = float(np.median(ym[:Y0_SAMPLES]))
    held = holdout_mask(t)
    full, train, test = (_Problem(t, u, y, y0, mask) for mask in (None, ~held, held))
    y_peak, rate_peak = max(np.max(np.abs(ys)), 1e-9), max(np.max(np.abs(dys)), 1e-9)
    grid_delay = min(max_delay, 0.25 * (tm[-1] - tm[0]))
    fits = _candidates(train, dt, max_delay, grid_delay, y_peak, rate_peak)
    kind, reason, ranked = _select(full, test, fits, np.max(np.abs(ys)))
    chosen, _ = _fit_kind(full, kind, fits[kind], dt, max_delay)
    model = full.simulate(*chosen)
    resid = model - ym
    sst = float(np.sum((ym - ym.mean()) ** 2))
    tau, delay, u_max, a_max, k = (float(x) for x in chosen)
    return ChannelFit(tau=tau, delay=delay, u_max=u_max, a_max=a_max,
                      r2=1.0 - float(resid @ resid) / sst if sst > 0 else math.nan,
                      rms=float(np.sqrt(np.mean(resid ** 2))), n=int(ym.size), y0=y0,
                      y_peak=float(np.max(np.abs(model))),
                      rate_peak=float(np.max(np.abs(np.diff(model) / np.diff(tm)))),
                      noise=noise_std(tm, ym), k=k,
                      r2_holdout=next(r for kd, _, r in ranked if kd == kind), model=kind,
                      reason=reason, candidates=ranked)

"""The coupled skid-steer candidate (core.skid_lag), fitted and chosen on held-out data.

:mod:`.lagselect` fits each channel apart.  A skid-steer base couples them (unequal sides:
turning in place drives it forwards, driving straight turns it) and its yaw rate creeps up
during a turn (slip: the effective track width relaxes).  Here the model of
:mod:`~diffbot_interception.core.skid_lag` is fitted on the same fitting part as the
per-channel structures and scored on the same held-out blocks
(:func:`.lagselect.holdout_mask`).  It is linear in its gains for given time constants, so
for each (tau_w, tau_s) of a small grid the gains are a least-squares solve on unit lags
of the commands (one delay, the plant's: the larger channel delay).  It is chosen only
when it lowers a channel's held-out error by LIMIT_GAIN per part it adds and is no worse
on the other; then it is refitted on the whole record.  It is fitted without limits; a
saturation or rate limit the per-channel fits found stays in the plant (``plant.*``).

Reference: issue 22 item 2; Mandow et al. 2007, "Experimental kinematics for wheeled
skid-steer mobile robots"; L. Ljung, "System Identification", 2nd ed., section 16.4.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from diffbot_interception.core.skid_lag import simulate_skid, slip_column
from diffbot_interception.core.velocity_lag import simulate_lag
from diffbot_interception.identification.lagfit import LIMIT_GAIN
from diffbot_interception.identification.lagselect import holdout_mask

TAU_S_GRID = np.geomspace(0.1, 3.0, 12)  # [s] slip time constants tried
TAU_W_SCALE = np.linspace(0.6, 1.4, 9)  # times the per-channel tau_w


@dataclass(frozen=True)
class SkidFit:
    """The skid candidate's parameters (core.skid_lag), scores and verdict.

    ``params``: k_v, k_w, k_vw, k_wv, k_s, tau_v, tau_w, tau_s, delay (refitted on the whole
    record when chosen); ``r2_holdout``: (v, omega) held-out R^2; ``r2``: on the whole
    record; ``chosen``: whether it replaces the per-channel models; ``reason``: one line.
    """

    params: dict
    r2_holdout: tuple
    r2: tuple
    chosen: bool
    reason: str

    def response(self, t, u) -> np.ndarray:
        """(v, omega) of the model on t under the commands u (n, 2), shape (n, 2)."""
        return np.column_stack(simulate_skid(t, u[:, 0], u[:, 1], self.params))


def _r2(y, model, m):
    sst = float(np.sum((y[m] - y[m].mean()) ** 2))
    return 1.0 - float(np.sum((y[m] - model[m]) ** 2)) / sst if sst > 0 else math.nan


def _solve(cols, y, m):
    """Least-squares gains of the columns (k, n) on the samples m; their model."""
    a = np.column_stack([c[m] for c in cols])
    g, *_ = np.linalg.lstsq(a, y[m], rcond=None)
    return g, sum(gi * c for gi, c in zip(g, cols))


def _fit(t, u, y, fits, m, slips):
    """The model's params fitted on samples m (v: two gains; omega: a grid on the time
    constants, three gains each); ``slips``: {tau_s: slip column} (:func:`slip_column`)."""
    d = max(fits[0].delay, fits[1].delay)

    def lag(col, tau):
        return simulate_lag(t, col, tau, d)

    (k_v, k_vw), _ = _solve([lag(u[:, 0], fits[0].tau), lag(u[:, 1], fits[0].tau)], y[:, 0], m)
    best = (math.inf, None)
    for tau_w in fits[1].tau * TAU_W_SCALE:
        fast = [lag(u[:, 1], tau_w), lag(u[:, 0], tau_w)]
        for tau_s, col in slips.items():
            g, model = _solve(fast + [lag(col, tau_w)], y[:, 1], m)
            sse = float(np.sum((y[m, 1] - model[m]) ** 2))
            if sse < best[0]:
                best = (sse, (tau_w, tau_s, g))
    tau_w, tau_s, (k_w, k_wv, k_s) = best[1]
    return {'k_v': float(k_v), 'k_w': float(k_w), 'k_vw': float(k_vw), 'k_wv': float(k_wv),
            'k_s': float(k_s), 'tau_v': float(fits[0].tau), 'tau_w': float(tau_w),
            'tau_s': float(tau_s), 'delay': float(d)}


def fit_skid(t, u, y, fits):
    """The skid candidate of the record (t (n,), u (n, 2), y (n, 2) with NaN at command
    times) against the per-channel ``fits`` (v, omega ChannelFit).  It is fitted without
    limits; a saturation or rate limit of the per-channel fits stays in the plant beside it."""
    held = holdout_mask(t)
    slips = {float(tau_s): slip_column(t, u[:, 1], tau_s) for tau_s in TAU_S_GRID}
    ok = np.isfinite(y[:, 0]) & np.isfinite(y[:, 1])
    train, test = ok & ~held, ok & held
    p = _fit(t, u, y, fits, train, slips)
    model = np.column_stack(simulate_skid(t, u[:, 0], u[:, 1], p))
    r2h = tuple(_r2(y[:, c], model[:, c], test) for c in range(2))
    own = tuple(f.r2_holdout for f in fits)
    # parts added: v one (the coupling), omega two (coupling, slip)
    wins = [(1.0 - r2h[c]) * (1.0 + LIMIT_GAIN) ** n < 1.0 - own[c] for c, n in ((0, 1), (1, 2))]
    no_worse = all(r2h[c] >= own[c] - 1e-3 for c in range(2))
    chosen = any(wins) and no_worse
    if chosen:
        p = _fit(t, u, y, fits, ok, slips)
        model = np.column_stack(simulate_skid(t, u[:, 0], u[:, 1], p))
    r2 = tuple(_r2(y[:, c], model[:, c], ok) for c in range(2))
    steady = p['k_w'] + p['k_s']
    verdict = ('chosen: it lowers the held-out error' if chosen else
               'not chosen: it does not lower the held-out error enough')
    reason = (f'coupled skid-steer (skid_lag): held-out R^2 v {r2h[0]:.3f}, omega {r2h[1]:.3f} '
              f'against {own[0]:.3f}, {own[1]:.3f} per channel; {verdict}; yaw rate '
              f'{p["k_w"]:.3g} x its command at once, {steady:.3g} x in a steady turn (slip, '
              f'tau {p["tau_s"]:.2g} s; effective track width {1.0 / steady:.3g} x the '
              f'driver\'s), coupling v per omega {p["k_vw"]:.3g} m/rad, omega per v '
              f'{p["k_wv"]:.3g} rad/m')
    return SkidFit(params=p, r2_holdout=r2h, r2=r2, chosen=chosen, reason=reason)

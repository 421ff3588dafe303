"""The figure of ``diffbot identify``: measured against modelled response, per channel.

Rows are the channels (v, omega); the left column shows the whole record, the right one
ZOOM seconds around the largest command change of that channel.  Each axis shows the
command, the measured velocity, every candidate structure's response (thin, with its
held-out R^2) and the chosen model's response
(:meth:`~diffbot_interception.identification.sysid.Identification.model_response`, i.e. the one
:func:`~diffbot_interception.core.velocity_lag.simulate_lag`); the legend gives the fitted
values.  Built on the Agg backend as a :class:`matplotlib.figure.Figure` never registered
with pyplot, as :mod:`diffbot_interception.plots` does.
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402  (after the backend is chosen)

from diffbot_interception.identification.lagselect import model_label  # noqa: E402

DPI = 110
ZOOM = 2.0  # [s] span of the right column, around the largest command change
NAMES = ((r'$v$', 'm/s', r'$v_{max}$', r'$a_{max}$', 'm/s$^2$'),
         (r'$\omega$', 'rad/s', r'$\omega_{max}$', r'$\alpha_{max}$', 'rad/s$^2$'))


def _limit_text(value, unit):
    return 'not seen' if math.isnan(value) else f'{value:.3g} {unit}'


def fit_label(fit, names) -> str:
    """Legend text of one channel's fit: tau, delay, saturations, R^2 and residual RMS."""
    _, unit, u_name, a_name, a_unit = names
    return (rf'chosen {model_label(fit.model)}: $\tau$ = {1e3 * fit.tau:.1f} ms, delay = '
            f'{1e3 * fit.delay:.1f} ms, gain {fit.k:.3g}, '
            f'{u_name} = {_limit_text(fit.u_max, unit)}, '
            f'{a_name} = {_limit_text(fit.a_max, a_unit)}\n'
            f'$R^2$ = {fit.r2:.3f} (held-out {fit.r2_holdout:.3f}), residual RMS = '
            f'{fit.rms:.3g} {unit}, n = {fit.n}')


def skid_label(skid, c) -> str:
    """Legend text of the chosen skid model (core.skid_lag) on channel c."""
    p = skid.params
    if c == 0:
        part = f'gain {p["k_v"]:.3g}, v per omega {p["k_vw"]:.3g} m/rad'
    else:
        part = (f'gain {p["k_w"]:.3g} -> {p["k_w"] + p["k_s"]:.3g} in a turn (slip, '
                rf'$\tau_s$ = {p["tau_s"]:.2g} s), omega per v {p["k_wv"]:.3g} rad/m')
    tau = p['tau_v'] if c == 0 else p['tau_w']
    return (rf'chosen coupled skid-steer (skid_lag): $\tau$ = {1e3 * tau:.1f} ms, delay = '
            f'{1e3 * p["delay"]:.1f} ms, {part}\n$R^2$ = {skid.r2[c]:.3f} (held-out '
            f'{skid.r2_holdout[c]:.3f})')


def _zoom_window(t, u):
    """ZOOM seconds starting a quarter before the largest command change."""
    k = int(np.argmax(np.abs(np.diff(u)))) + 1 if u.size > 1 else 0
    start = max(t[0], t[k] - 0.25 * ZOOM)
    return start, min(t[-1], start + ZOOM)


def _draw(ax, t, u, y, model, m, label, others=()):
    ax.step(t, u, where='post', color='0.55', lw=1.0, ls='--', label='command')
    ax.plot(t[m], y[m], '.', color='C0', ms=2.5, alpha=0.6, label='measured (/odom)')
    for i, (kind, r2, response) in enumerate(others):  # every structure tried, thin
        ax.plot(t[m], response[m], color=f'C{4 + i % 6}', lw=0.7, alpha=0.7,
                label=f'candidate {model_label(kind)}: held-out $R^2$ {r2:.3f}')
    ax.plot(t[m], model[m], color='C3', lw=1.3, label=label)
    ax.grid(True, alpha=0.4)


def identification_figure(ident, title: str = '') -> Figure:
    """One figure of measured against modelled (v, omega) of an Identification."""
    fig = Figure(figsize=(13.0, 7.5), layout='constrained')
    axes = fig.subplots(2, 2, gridspec_kw={'width_ratios': (2.2, 1.0)})
    model = ident.model_response()
    for c, (fit, names) in enumerate(zip((ident.v, ident.w), NAMES)):
        u, y = ident.u[:, c], ident.y[:, c]
        m = np.isfinite(y)
        chosen = 'skid_lag' if ident.coupled else fit.model
        others = [x for x in ident.candidate_responses(c) if x[0] != chosen]
        label = skid_label(ident.skid, c) if ident.coupled else fit_label(fit, names)
        for col in range(2):
            _draw(axes[c, col], ident.t, u, y, model[:, c], m, label, others)
        lo, hi = _zoom_window(ident.t, u)
        axes[c, 1].set_xlim(lo, hi)
        inside = m & (ident.t >= lo) & (ident.t <= hi)
        span = np.concatenate([y[inside], model[inside, c], u[(ident.t >= lo) & (ident.t <= hi)]])
        if span.size:
            pad = 0.08 * max(float(np.ptp(span)), 1e-6)
            axes[c, 1].set_ylim(span.min() - pad, span.max() + pad)
        axes[c, 0].set_ylabel(f'{names[0]} [{names[1]}] (source: {ident.velocity_source[c]})')
        axes[c, 0].legend(loc='upper right', fontsize=6)
        axes[c, 1].set_title(f'zoom on the largest step of {names[0]}', fontsize=9)
    for col in range(2):
        axes[1, col].set_xlabel('t [s]')
    odo = ident.odometry
    head = 'Velocity loop: measured against modelled response'
    fig.suptitle(f'{head}{" - " + title if title else ""}\nodometry {odo.rate:.4g} Hz '
                 f'(jitter {1e3 * odo.jitter:.2g} ms), noise xy {1e3 * odo.noise_xy:.2g} mm, '
                 f'theta {1e3 * odo.noise_theta:.2g} mrad', fontsize=11)
    return fig


def write_identification_figure(ident, path, title: str = '') -> Path:
    """Write :func:`identification_figure` as a PNG file at ``path``; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = identification_figure(ident, title)
    fig.savefig(path, dpi=DPI)
    fig.clear()
    return path

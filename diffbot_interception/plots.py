"""Figures like the paper's Figures 6-9 (and the wheel torques) from plain arrays.

The functions take one :class:`RunSeries` per run, so they serve the offline
simulator (:func:`series_from_sim`) and reports from recorded bags alike; sample
times may be non-uniform and runs may have different time bases.  No ROS import.

Figures are built as :class:`matplotlib.figure.Figure` objects on the Agg backend,
never registered with pyplot, so nothing stays open after :func:`write_figures`.

Reference: section 4 of the paper, Figures 6 (XY paths), 7 (posture error), 8 (its zoom
on the transient) and 9 (velocity control signals).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import matplotlib

matplotlib.use('Agg')
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402  (after the backend is chosen)

from diffbot_interception.plot_jobs import save_figures  # noqa: E402

DPI = 110
ZOOM = (0.0, 1.5)  # [s] time window of Figure 8 and of the right column of Figure 9
CLIP_PERCENTILE = 0.5  # [%] trimmed at each end to choose the y-range of commands/torques
ERR_LABELS = ('$x_e$ [m]', '$y_e$ [m]', r'$\theta_e$ [rad]')


@dataclass(frozen=True, eq=False)
class RunSeries:
    """The arrays of one run, all sampled at ``t``.

    Attributes
    ----------
    label : str
        Legend entry (matplotlib mathtext allowed).
    t : ndarray, shape (steps,)
        Sample times [s], increasing, possibly non-uniform.
    pose : ndarray, shape (steps, 3)
        Robot pose (x [m], y [m], theta [rad]).
    ref : ndarray, shape (steps, 3)
        Reference pose (x_r [m], y_r [m], theta_r [rad]).
    err : ndarray, shape (steps, 3)
        Posture error (x_e [m], y_e [m], theta_e [rad]) in the robot frame, eq. (4).
    cmd : ndarray, shape (steps, 2)
        Velocity command (v_c [m/s], w_c [rad/s]).
    torque : ndarray, shape (steps, 2), optional
        Wheel torques (tau_R, tau_L) [N m]; NaN where unknown.
    path : ndarray, shape (k, 2), optional
        The reference's path in the plane (x [m], y [m]) when it follows one (a planner's
        or a file's), drawn under the runs in Figure 6; NaN rows break the line (replans).
    """

    label: str
    t: np.ndarray
    pose: np.ndarray
    ref: np.ndarray
    err: np.ndarray
    cmd: np.ndarray
    torque: Optional[np.ndarray] = None
    path: Optional[np.ndarray] = None

    def __post_init__(self):
        t = np.asarray(self.t, dtype=np.float64)
        if t.ndim != 1 or t.size == 0:
            raise ValueError(f'RunSeries {self.label!r}: t must have shape (steps,), '
                             f'got {t.shape}')
        object.__setattr__(self, 't', t)
        for name, cols in (('pose', 3), ('ref', 3), ('err', 3), ('cmd', 2), ('torque', 2)):
            value = getattr(self, name)
            if value is None and name == 'torque':
                continue
            arr = np.asarray(value, dtype=np.float64)
            if arr.shape != (t.size, cols):
                raise ValueError(f'RunSeries {self.label!r}: {name} must have shape '
                                 f'({t.size}, {cols}), got {arr.shape}')
            object.__setattr__(self, name, arr)
        if self.path is not None:
            path = np.asarray(self.path, dtype=np.float64)
            if path.ndim != 2 or path.shape[1] != 2:
                raise ValueError(f'RunSeries {self.label!r}: path must have shape (k, 2), '
                                 f'got {path.shape}')
            object.__setattr__(self, 'path', path)


def series_from_sim(result, i: int, label: str) -> RunSeries:
    """Row ``i`` of a :class:`~diffbot_interception.core.simulate.SimResult` as a RunSeries.

    The torque of the last sample is NaN: no plant step follows it.
    """
    torque = np.array(result.torque[i], dtype=np.float64)
    torque[-1] = np.nan
    return RunSeries(label=label, t=result.t, pose=result.state[i, :, :3], ref=result.reference(i)[:, :3],
                     err=result.err[i], cmd=result.cmd[i], torque=torque)


def _color(i: int):
    return f'C{i % 10}'


def _shade(ax, window, runs) -> None:
    """Shade the perturbation window, clipped to the runs' time span."""
    if window is None:
        return
    t_lo = min(r.t[0] for r in runs)
    t_hi = max(r.t[-1] for r in runs)
    t0, t1 = max(window[0], t_lo), min(window[1], t_hi)
    if t1 > t0:
        ax.axvspan(t0, t1, color='tab:red', alpha=0.10, lw=0, label='perturbation')


def _suptitle(fig, what: str, title: str, note: str = '') -> None:
    text = f'{what} - {title}' if title else what
    fig.suptitle(f'{text}\n{note}' if note else text)


def _draw_xy(ax, runs, window, span):
    """XY paths of the samples in time ``span``; the reference dashed on top."""
    order = _zorders([r.pose[:, :2] for r in runs])
    paths = []
    for r in runs:
        if r.path is not None and not any(p.shape == r.path.shape and np.array_equal(
                p, r.path, equal_nan=True) for p in paths):
            ax.plot(r.path[:, 0], r.path[:, 1], color='0.55', lw=3.0, alpha=0.5, zorder=1,
                    label='path' if not paths else None)
            paths.append(r.path)
    drawn = []
    for r in runs:
        m = _inside(r.t, span)
        if not any(d.shape == r.ref.shape and np.allclose(d, r.ref, equal_nan=True)
                   for d in drawn):
            first = not drawn
            ax.plot(r.ref[m, 0], r.ref[m, 1], 'k--', lw=1.0, zorder=4,
                    label='reference' if first else None)
            ax.plot(r.ref[0, 0], r.ref[0, 1], 'ks', ms=8, mfc='none', zorder=4,
                    label='reference start' if first else None)
            drawn.append(r.ref)
    for i, r in enumerate(runs):
        m = _inside(r.t, span)
        ax.plot(r.pose[m, 0], r.pose[m, 1], color=_color(i), lw=1.4, label=r.label,
                zorder=order[i])
    if window is not None:
        for i, r in enumerate(runs):
            m = _inside(r.t, span) & _inside(r.t, window)
            ax.plot(r.pose[m, 0], r.pose[m, 1], color=_color(i), lw=5, alpha=0.3)
        ax.plot([], [], color='0.6', lw=5, alpha=0.5, label='perturbation window')
    starts = np.array([r.pose[0, :2] for r in runs])
    ax.plot(starts[:, 0], starts[:, 1], 'ko', ms=7, zorder=5, label='robot start')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.grid(True, alpha=0.4)


def _fig_xy(runs, window, title):
    """Figure 6: XY paths against the reference (left) and the first ZOOM seconds (right)."""
    fig = Figure(figsize=(13.0, 6.8), layout='constrained')
    axes = fig.subplots(1, 2)
    _draw_xy(axes[0], runs, window, (-np.inf, np.inf))
    zoom = _zoom_span(runs)
    _draw_xy(axes[1], runs, window, zoom)
    axes[1].set_title(f't in [{zoom[0]:g}, {zoom[1]:g}] s (transient)', fontsize=10)
    fig.legend(*axes[0].get_legend_handles_labels(), loc='outside right center', fontsize=8)
    _suptitle(fig, 'XY path (Fig. 6)', title)
    return fig


def _fig_errors(runs, window, title, eps_c=None, zoom=None):
    """Figures 7 and 8: x_e, y_e, theta_e against t, optionally zoomed on ``zoom``."""
    fig = Figure(figsize=(9.0, 8.5), layout='constrained')
    axes = fig.subplots(3, 1, sharex=True)
    order = _zorders([r.err for r in runs])
    if zoom is not None and window is not None and (window[0] >= zoom[1] or window[1] <= zoom[0]):
        window = None  # not visible in the zoom
    for k, ax in enumerate(axes):
        for i, r in enumerate(runs):
            ax.plot(r.t, r.err[:, k], color=_color(i), lw=1.2, label=r.label, zorder=order[i])
        ax.axhline(0.0, color='0.5', lw=0.8)
        if eps_c is not None:
            ax.axhspan(-eps_c, eps_c, color='tab:green', alpha=0.15, lw=0,
                       label=rf'$\pm\varepsilon_c$ = {eps_c:g} (convergence band)')
        _shade(ax, window, runs)
        ax.set_ylabel(ERR_LABELS[k])
        ax.grid(True, alpha=0.4)
        if zoom is not None:
            ax.set_ylim(*_data_limits([r.err[_inside(r.t, zoom), k] for r in runs], pad=0.06))
    if zoom is not None:
        axes[-1].set_xlim(*zoom)
    axes[-1].set_xlabel('t [s]')
    fig.legend(*axes[0].get_legend_handles_labels(), loc='outside lower center', ncol=3,
               fontsize=8)
    what = 'Posture error, zoom (Fig. 8)' if zoom is not None else 'Posture error (Fig. 7)'
    _suptitle(fig, what, title)
    return fig


def _inside(t, span):
    return (t >= span[0]) & (t <= span[1])


def _zoom_span(runs):
    """ZOOM counted from the earliest sample (bags may not start at t = 0)."""
    t0 = min(r.t[0] for r in runs)
    return t0 + ZOOM[0], t0 + ZOOM[1]


def _zorders(arrays):
    """Line z-orders in [2, 3): the smoother a run (less total variation), the more on top."""
    tv = [float(np.nansum(np.abs(np.diff(a, axis=0)))) for a in arrays]
    rank = np.argsort(np.argsort(tv)[::-1])
    return [2.0 + r / max(len(arrays), 1) for r in rank]


def _data_limits(arrays, pad=0.05, percentile=0.0):
    """y-limits covering ``arrays`` (NaN ignored), each trimmed by ``percentile`` per end."""
    finite = [a[np.isfinite(a)] for a in map(np.asarray, arrays)]
    ends = [np.percentile(a, [percentile, 100.0 - percentile]) for a in finite if a.size]
    if not ends:
        return -1.0, 1.0
    lo, hi = min(e[0] for e in ends), max(e[1] for e in ends)
    span = hi - lo if hi - lo > 1e-9 else max(1.0, abs(hi))
    return lo - pad * span, hi + pad * span


def _mark_clipped(ax, t, a, lims, span, color, zorder) -> None:
    """Triangles on the axes' edge at samples of ``span`` beyond ``lims``."""
    inside = _inside(t, span)
    for mask, edge, marker in ((a > lims[1], lims[1], '^'), (a < lims[0], lims[0], 'v')):
        mask = mask & inside
        if mask.any():
            ax.plot(t[mask], np.full(mask.sum(), edge), marker, color=color, ms=5,
                    clip_on=False, zorder=zorder + 2)


def _off_scale_note(a, lims, names, units):
    """Legend suffix naming the peaks of the signals that leave the y-range."""
    notes = []
    for k in range(2):
        col = a[:, k][np.isfinite(a[:, k])]
        if col.size and (col.max() > lims[k][1] or col.min() < lims[k][0]):
            notes.append(f'|{names[k]}| peak {np.abs(col).max():.3g} {units[k]}')
    return f' (off scale: {", ".join(notes)})' if notes else ''


def _fig_signals(runs, arrays, names, units, what, window, title):
    """Two signals per run in rows; full time range (left) and ZOOM (right), shared y.

    ``arrays[i]`` (steps, 2) belongs to ``runs[i]``; None skips the run (colours stay).
    The y-range trims CLIP_PERCENTILE at each end per run, so singular spikes (the FOSMC
    with Table 2's lambdas crosses det B = 0) do not flatten the rest; off-scale samples
    are marked by triangles at the edge and their peak is given in the legend.
    """
    fig = Figure(figsize=(12.0, 7.5), layout='constrained')
    axes = fig.subplots(2, 2, sharex='col', sharey='row')
    used = [a for a in arrays if a is not None]
    lims = [_data_limits([a[:, k] for a in used], percentile=CLIP_PERCENTILE) for k in range(2)]
    order = _zorders([np.zeros((1, 2)) if a is None else a for a in arrays])
    zoom = _zoom_span(runs)
    for i, (r, a) in enumerate(zip(runs, arrays)):
        if a is None:
            continue
        label = r.label + _off_scale_note(a, lims, names, units)
        for k in range(2):
            for col, span in enumerate(((-np.inf, np.inf), zoom)):
                ax = axes[k, col]
                ax.plot(r.t, a[:, k], color=_color(i), lw=1.0, zorder=order[i],
                        label=label if k == col == 0 else None)
                _mark_clipped(ax, r.t, a[:, k], lims[k], span, _color(i), order[i])
    for k in range(2):
        for ax in axes[k]:
            _shade(ax, window, runs)
            ax.set_ylim(*lims[k])
            ax.grid(True, alpha=0.4)
        axes[k, 0].set_ylabel(f'{names[k]} [{units[k]}]')
        axes[k, 1].set_xlim(zoom[0], min(zoom[1], max(r.t[-1] for r in runs)))
    axes[1, 0].set_xlabel('t [s]')
    axes[1, 1].set_xlabel('t [s] (zoom)')
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc='outside lower center', ncol=2,
               fontsize=8)
    _suptitle(fig, what, title, f'y-range trims {CLIP_PERCENTILE:g}% of samples per end; '
              'triangles mark off-scale samples')
    return fig


def write_figures(runs: Sequence[RunSeries], out_dir, perturb_window=None, title: str = '',
                  eps_c: Optional[float] = None, jobs: int = 1) -> list[Path]:
    """Write the paper-style figures of ``runs`` as PNG files into ``out_dir``.

    Parameters
    ----------
    runs : sequence of RunSeries
        One entry per run; colours follow the order.
    out_dir : str or Path
        Created if missing.
    perturb_window : (t0, t1) or None
        Perturbation window [s], shaded in the time plots and thickened in the XY plot.
    title : str
        Appended to every figure's title (e.g. the scenario).
    eps_c : float, optional
        Convergence band [m, rad] drawn in the posture-error figures.
    jobs : int
        2 or more: a forked process draws every second figure meanwhile
        (:func:`diffbot_interception.plot_jobs.save_figures`; the same files).

    Returns
    -------
    list of Path
        ``fig6_xy.png``, ``fig7_posture_error.png``, ``fig8_posture_error_zoom.png``,
        ``fig9_velocity_commands.png`` and, if any run has torques, ``fig_torques.png``.
    """
    runs = list(runs)
    if not runs:
        raise ValueError('write_figures needs at least one run')
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    w, zoom = perturb_window, _zoom_span(runs)
    makers = {
        'fig6_xy.png': lambda: _fig_xy(runs, w, title),
        'fig7_posture_error.png': lambda: _fig_errors(runs, w, title, eps_c),
        'fig8_posture_error_zoom.png': lambda: _fig_errors(runs, w, title, eps_c, zoom),
        'fig9_velocity_commands.png': lambda: _fig_signals(
            runs, [r.cmd for r in runs], ('$v_c$', r'$\omega_c$'), ('m/s', 'rad/s'),
            'Velocity commands (Fig. 9)', w, title)}
    if any(r.torque is not None for r in runs):
        makers['fig_torques.png'] = lambda: _fig_signals(
            runs, [r.torque for r in runs], (r'$\tau_R$', r'$\tau_L$'), ('N m', 'N m'),
            'Wheel torques', w, title)
    return save_figures(makers, out, DPI, jobs)

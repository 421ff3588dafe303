"""A study's figures: box plots per combo, J against each varied parameter, grid heatmaps.

All figures are PNGs under ``DIR/figures/`` on the Agg backend (no display needed);
J is drawn on a log axis (it spans decades across draws).  Diverged runs are left out.
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
from matplotlib.figure import Figure  # noqa: E402  (after the backend is chosen)

from diffbot_interception.core.combos import NAMES  # noqa: E402
from diffbot_interception.studies.stats import group_rows  # noqa: E402

BOX_METRICS = (('J_itse_pose', 'J_ITSE, θ_e = θ_r - θ [-]', True),
               ('J_itse_own', "J_ITSE, strategy's θ_e [-]", True),
               ('T_c', 'T_c [s]', False), ('energy_total', 'wheel work [J]', True))


def _finite(values):
    return [v for v in values if isinstance(v, (int, float)) and math.isfinite(v)]


def _save(fig, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path.name


def box_plots(spec, rows, out: Path) -> list:
    """One figure per measure: a box per combo, one panel per grid point (4 a row)."""
    groups, names = group_rows(rows), []
    points = spec.grid_points
    cols = min(4, len(points))
    rows_ = math.ceil(len(points) / cols)
    for metric, label, log in BOX_METRICS:
        fig = Figure(figsize=(max(5.0, 3.4 * cols), 3.6 * rows_))
        for g, point in enumerate(points):
            ax = fig.add_subplot(rows_, cols, g + 1)
            data, labels = [], []
            for combo in spec.combos:
                vals = _finite(r[metric] for r in groups.get((g, combo.key), {}).values()
                               if not r['diverged'])
                data.append(vals or [math.nan])
                labels.append(NAMES.get(combo.key, combo.key))
            ax.boxplot(data, showfliers=True)
            ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30, ha='right', fontsize=7)
            if log and any(v > 0 for d in data for v in d if math.isfinite(v)):
                ax.set_yscale('log')
            ax.set_title(', '.join(f'{k}={v}' for k, v in point.items()) or 'all samples', fontsize=8)
            ax.set_ylabel(label if g % cols == 0 else '')
        names.append(_save(fig, out / f'box_{metric}.png'))
    return names


def scatter_plots(spec, rows, out: Path) -> list:
    """J_ITSE (equal terms) against each randomly drawn parameter, one colour per combo."""
    names = []
    for param, (dist, _) in spec.random.items():
        if dist == 'choice':
            continue
        fig = Figure(figsize=(6.0, 4.0))
        ax = fig.add_subplot(1, 1, 1)
        for combo in spec.combos:
            pts = [(r[param], r['J_itse_pose']) for r in rows
                   if r['combo'] == combo.key and not r['diverged'] and r['J_itse_pose'] > 0]
            if pts:
                xs, ys = zip(*pts)
                ax.scatter(xs, ys, s=6, alpha=0.5, label=NAMES.get(combo.key, combo.key))
        ax.set_yscale('log')
        ax.set_xlabel(param)
        ax.set_ylabel('J_ITSE, θ_e = θ_r - θ [-]')
        ax.legend(fontsize=7)
        names.append(_save(fig, out / f'J_vs_{param}.png'))
    return names


def heatmaps(spec, rows, out: Path) -> list:
    """Mean J_ITSE (equal terms) over the first two grid axes (the others at their first
    value), one panel per combo; product designs only."""
    axes = list(spec.grid)
    if len(axes) < 2 or spec.design != 'product':
        return []
    a, b = axes[:2]
    va, vb = spec.grid[a], spec.grid[b]
    groups = group_rows(rows)
    fig = Figure(figsize=(4.0 * len(spec.combos), 3.6))
    for c, combo in enumerate(spec.combos):
        grid = [[math.nan] * len(va) for _ in vb]
        for g, point in enumerate(spec.grid_points):
            vals = _finite(r['J_itse_pose'] for r in groups.get((g, combo.key), {}).values()
                           if not r['diverged'])
            if vals:
                cell = grid[vb.index(point[b])][va.index(point[a])]
                grid[vb.index(point[b])][va.index(point[a])] = (
                    sum(vals) / len(vals) if math.isnan(cell) else cell)
        ax = fig.add_subplot(1, len(spec.combos), c + 1)
        im = ax.imshow(grid, origin='lower', aspect='auto', cmap='viridis')
        ax.set_xticks(range(len(va)), [str(v) for v in va], fontsize=7)
        ax.set_yticks(range(len(vb)), [str(v) for v in vb], fontsize=7)
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        ax.set_title(NAMES.get(combo.key, combo.key), fontsize=8)
        fig.colorbar(im, ax=ax, label='mean J_ITSE (pose)')
    return [_save(fig, out / f'heatmap_{a}_{b}.png')]


def write_figures(spec, rows, out_dir) -> list:
    """Every study figure into ``out_dir``; returns their paths relative to its parent."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = box_plots(spec, rows, out) + scatter_plots(spec, rows, out) + heatmaps(spec, rows, out)
    return [f'{out.name}/{n}' for n in names]

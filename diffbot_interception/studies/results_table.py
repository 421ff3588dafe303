"""The README's "Choosing a controller" tables from a study's summary.json (no numbers typed).

    python -m diffbot_interception.studies.results_table config/studies/controllers/results/summary.json

prints, per grid point (path), each combination's path error mean / p95 / max [mm] and time
to goal [s] as mean (bootstrap 95 % CI) over the samples (the time to goal over the runs
that reached the end, counted), then the ``compare`` section condensed: per opponent and
metric, at how many paths the compared combination wins / loses / is undecided, and the
range of its mean difference over the paths.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

COLUMNS = (('path_error_mean', 1e3), ('path_error_p95', 1e3), ('path_error_max', 1e3),
           ('time_to_goal', 1.0))


def _cell(m: dict, scale: float, digits: int) -> str:
    if m.get('mean') is None:
        return '-'
    lo, hi = m['ci95']
    return f"{m['mean'] * scale:.{digits}f} ({lo * scale:.{digits}f}-{hi * scale:.{digits}f})"


def _path_name(grid: dict) -> str:
    return Path(grid.get('path.file', '?')).stem


def groups_markdown(summary: dict) -> list:
    """One table per path: combo, path error mean / p95 / max [mm], time to goal [s]."""
    lines, last = [], None
    for g in summary['groups']:
        if g['grid_point'] != last:
            last = g['grid_point']
            lines += ['', f"**{_path_name(g['grid'])}** ({g['n']} paired samples)", '',
                      '| controller | path error mean [mm] | p95 [mm] | max [mm] | time to goal [s] (reached) |',
                      '| --- | --- | --- | --- | --- |']
        m = g['metrics']
        cells = [_cell(m[name], scale, 1 if scale > 1 else 2) for name, scale in COLUMNS]
        if m['path_error_p95']['n'] < g['n']:  # the histogram's p95 is NaN beyond 1 m
            cells[1] += f" [{g['n'] - m['path_error_p95']['n']} runs > 1 m left out]"
        reached = m['time_to_goal']['n']
        lines.append(f"| {g['combo']} | {cells[0]} | {cells[1]} | {cells[2]} | {cells[3]} "
                     f"({reached}/{g['n']}) |")
    return lines


def compare_markdown(summary: dict) -> list:
    """Per opponent and metric: wins / losses / undecided over the paths, the mean difference range."""
    entries = summary.get('compare') or []
    if not entries:
        return []
    who = entries[0]['combo']
    table: dict = {}
    for e in entries:
        table.setdefault((e['against'], e['metric']), []).append(e)
    lines = ['', f'| {who} against | metric | wins / loses / undecided (of paths) | '
             'mean difference over the paths | ratio of means over the paths |', '| --- | --- | --- | --- | --- |']
    for (other, metric), es in table.items():
        count = {v: sum(e['verdict'] == v for e in es) for v in ('wins', 'loses', 'undecided')}
        diffs = [e['difference'] for e in es if e['difference'] is not None]
        ratios = [e['ratio'] for e in es if e['ratio'] is not None and math.isfinite(e['ratio'])]
        scale, unit = (1e3, 'mm') if metric.startswith('path_error') else (1.0, 's')
        d = f'{min(diffs) * scale:+.1f} to {max(diffs) * scale:+.1f} {unit}' if diffs else '-'
        r = f'{min(ratios):.2f} to {max(ratios):.2f}' if ratios else '-'
        lines.append(f"| {other} | {metric} | {count['wins']} / {count['loses']} / {count['undecided']} | {d} | {r} |")
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='python -m diffbot_interception.studies.results_table',
                                description=__doc__.split('\n\n', 2)[2])
    p.add_argument('summary', type=Path, help="a study's summary.json")
    args = p.parse_args(argv)
    summary = json.loads(args.summary.read_text())
    print('\n'.join(groups_markdown(summary) + compare_markdown(summary)))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

"""Statistics of a study: per-group distributions with bootstrap CIs, paired comparisons.

Rows are samples.csv rows (dicts).  A group is one combo at one grid point.  Diverged
runs are counted (``n_diverged``) and left out of the distributions; a T_c that never
came (NaN) is left out of T_c's distribution and counted in ``n``.  In paired
comparisons a diverged run or a missing T_c loses to any finite value (ties count one
half).  Every random choice here is seeded from the spec's seed.
"""
from __future__ import annotations

import math

import numpy as np

#: measures summarised per group: (column, unit, meaning)
SUMMARY = (('J_itse_pose', '-', 'J_ITSE with theta_r - theta (equal terms)'),
           ('J_itse_own', '-', "J_ITSE with the strategy's own theta_e (what the paper tunes)"),
           ('T_c', 's', 'convergence time (Table 5), runs that converged'),
           ('energy_total', 'J', 'wheel work, integral of |tau omega| dt over both wheels'),
           ('peak_during_position', 'm', 'peak max(|x_e|, |y_e|) during the perturbation window'),
           ('w_total_variation', 'rad/s', 'total variation of w_c (oscillation)'))
BOOTSTRAP = 1000
#: columns computed from others (:func:`derived`)
DERIVED = ('peak_during_position',)


def derived(row: dict) -> dict:
    """Columns computed from others (the position error peak during the window)."""
    a, b = row.get('peak_during_x_e', math.nan), row.get('peak_during_y_e', math.nan)
    return {'peak_during_position': max(a, b) if not (math.isnan(a) or math.isnan(b)) else math.nan}


def bootstrap_ci(values: np.ndarray, rng, n_boot: int = BOOTSTRAP) -> list:
    """95 % percentile bootstrap CI of the mean of ``values`` (n,) ([nan, nan] if empty)."""
    n = len(values)
    if n == 0:
        return [math.nan, math.nan]
    means = np.empty(n_boot)
    block = max(1, min(n_boot, 2_000_000 // n))
    for start in range(0, n_boot, block):
        stop = min(n_boot, start + block)
        idx = rng.integers(0, n, (stop - start, n))
        means[start:stop] = values[idx].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return [float(lo), float(hi)]


def describe(values, rng) -> dict:
    """n, mean, std, bootstrap 95 % CI of the mean, q05, q50, q95 of the finite values."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {'n': 0, 'mean': None, 'std': None, 'ci95': [None, None], 'q05': None,
                'q50': None, 'q95': None}
    q05, q50, q95 = np.percentile(v, [5, 50, 95])
    return {'n': int(v.size), 'mean': float(v.mean()), 'std': float(v.std(ddof=1)) if v.size > 1 else 0.0,
            'ci95': bootstrap_ci(v, rng), 'q05': float(q05), 'q50': float(q50), 'q95': float(q95)}


def wilson(k: float, n: int) -> list:
    """Wilson score 95 % interval of a proportion k/n."""
    if n == 0:
        return [math.nan, math.nan]
    z, p = 1.959963984540054, k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [max(0.0, centre - half), min(1.0, centre + half)]


def _score(row: dict, metric: str) -> float:
    """The value compared in paired tests: +inf for a diverged run or a missing value."""
    v = row.get(metric, math.nan)
    if metric == 'peak_during_position':
        v = derived(row)[metric]
    return math.inf if row['diverged'] or not math.isfinite(v) else v


def paired(rows_a: dict, rows_b: dict, metric: str, higher: bool = False) -> dict:
    """Fraction of common samples where a is lower than b (``higher``: where a is higher)
    on ``metric``, ties one half, with its Wilson 95 % CI.  rows_*: {sample: row}."""
    common = sorted(set(rows_a) & set(rows_b))
    wins = 0.0
    for s in common:
        a, b = _score(rows_a[s], metric), _score(rows_b[s], metric)
        if a == b:
            wins += 0.5
        elif (a > b) if higher else (a < b):
            wins += 1.0
    n = len(common)
    return {'n': n, 'fraction': wins / n if n else None, 'ci95': wilson(wins, n)}


def verdict(ci: list) -> str:
    """'holds' if the whole CI of a fraction lies above 1/2, 'fails' below, else 'undecided'."""
    if ci[0] is None or (isinstance(ci[0], float) and math.isnan(ci[0])):
        return 'undecided'
    return 'holds' if ci[0] > 0.5 else ('fails' if ci[1] < 0.5 else 'undecided')


def group_rows(rows: list) -> dict:
    """{(grid_point, combo): {sample: row}}."""
    out: dict = {}
    for row in rows:
        out.setdefault((int(row['grid_point']), row['combo']), {})[int(row['sample'])] = row
    return out


def summarize_groups(spec, rows: list, measures=SUMMARY) -> list:
    """One entry per combo and grid point: n, n_diverged and the distributions of
    ``measures`` ((column, unit, meaning), default :data:`SUMMARY`)."""
    rng = np.random.default_rng([spec.seed, 7])
    groups = group_rows(rows)
    out = []
    for g, point in enumerate(spec.grid_points):
        for combo in spec.combos:
            members = list(groups.get((g, combo.key), {}).values())
            ok = [r for r in members if not r['diverged']]
            stats = {}
            for name, unit, _ in measures:
                vals = [derived(r)[name] if name == 'peak_during_position' else r[name] for r in ok]
                stats[name] = {**describe(vals, rng), 'unit': unit}
            out.append({'grid_point': g, 'grid': point, 'combo': combo.key, 'n': len(members),
                        'n_diverged': len(members) - len(ok), 'metrics': stats})
    return out


def paired_table(spec, rows: list, metrics=('J_itse_pose', 'J_itse_own', 'T_c')) -> list:
    """Every ordered pair of combos at every grid point: fraction of samples a beats b."""
    groups = group_rows(rows)
    out = []
    for g, point in enumerate(spec.grid_points):
        for i, a in enumerate(spec.combos):
            for b in spec.combos[i + 1:]:
                for metric in metrics:
                    res = paired(groups.get((g, a.key), {}), groups.get((g, b.key), {}), metric)
                    out.append({'grid_point': g, 'grid': point, 'a': a.key, 'b': b.key,
                                'metric': metric, 'n': res['n'],
                                'fraction_a_lower': res['fraction'], 'ci95': res['ci95']})
    return out

"""A study's own report (spec key ``report``): its measures, and where one combination wins.

::

    report:
      measures: [path_error_mean, path_error_p95, time_to_goal]   # distributions (default: stats.SUMMARY)
      paired: [path_error_mean]                                   # the all-pairs table (default: J, T_c)
      compare:                                                    # one combination against others
        combo: interception+fosmc
        against: [reference+fosmc, rpp, graceful, mppi]
        metrics: [path_error_mean, path_error_p95, time_to_goal]

For ``compare``, at every grid point, against each opponent and on each metric, sample by
sample (paired draws): the fraction of samples in which ``combo`` is lower (ties one half;
a diverged run or a missing value loses) with its Wilson 95 % CI, and the mean difference
combo - opponent over the samples where both are finite, with a bootstrap 95 % CI, and the
ratio of the means.  ``combo`` "wins" where the fraction's whole CI is above 1/2, "loses"
where it is below, and is "undecided" otherwise (:func:`.stats.verdict`'s rule).
"""
from __future__ import annotations

import math

import numpy as np

from diffbot_interception.core.errors import UsageError
from diffbot_interception.studies.stats import _score, bootstrap_ci, group_rows, paired, verdict

REPORT_KEYS = ('measures', 'paired', 'compare')
COMPARE_KEYS = ('combo', 'against', 'metrics')
#: units of the measures a report may name (others: '-')
UNITS = {'T_c': 's', 'T_c_pose': 's', 'energy_total': 'J', 'w_total_variation': 'rad/s',
         'v_total_variation': 'm/s', 'v_peak': 'm/s', 'w_peak': 'rad/s',
         'peak_during_position': 'm'}
WORDS = {'holds': 'wins', 'fails': 'loses', 'undecided': 'undecided'}


def unit(name: str) -> str:
    """The unit of measure ``name`` (path_* in m, *time* in s, as the simulator reports them)."""
    if name in UNITS:
        return UNITS[name]
    if name.startswith('path_error') or name.endswith('_m'):
        return 'm'
    return 's' if 'time' in name else '-'


def _names(key: str, value, known) -> list:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise UsageError(f'spec key {key!r}: needs a non-empty list of names, got {value!r}')
    bad = [v for v in value if v not in known]
    if bad:
        raise UsageError(f'spec key {key!r}: unknown {", ".join(bad)}; known: {", ".join(known)}')
    return list(value)


def check_report(body, combos, measures) -> dict:
    """The checked ``report`` of a spec (UsageError naming the key); {} if there is none."""
    if body is None:
        return {}
    if not isinstance(body, dict) or set(body) - set(REPORT_KEYS):
        raise UsageError(f'spec key \'report\': a mapping with keys {", ".join(REPORT_KEYS)}, got {body!r}')
    out = {k: _names(f'report.{k}', body[k], measures) for k in ('measures', 'paired') if k in body}
    if 'compare' in body:
        c = body['compare']
        if not isinstance(c, dict) or set(c) != set(COMPARE_KEYS):
            raise UsageError(f'spec key \'report.compare\': needs {", ".join(COMPARE_KEYS)}, got {c!r}')
        combo = _names('report.compare.combo', [c['combo']], combos)[0]
        against = _names('report.compare.against', c['against'], [k for k in combos if k != combo])
        out['compare'] = {'combo': combo, 'against': against,
                          'metrics': _names('report.compare.metrics', c['metrics'], measures)}
    return out


def _difference(rows_a: dict, rows_b: dict, metric: str, rng) -> dict:
    """Mean of a - b over the samples where both are finite, its bootstrap CI, the means' ratio."""
    pairs = [(_score(rows_a[s], metric), _score(rows_b[s], metric)) for s in sorted(set(rows_a) & set(rows_b))]
    pairs = np.array([p for p in pairs if math.isfinite(p[0]) and math.isfinite(p[1])]).reshape(-1, 2)
    if not len(pairs):
        return {'n_finite': 0, 'mean_a': None, 'mean_b': None, 'difference': None, 'ci95': [None, None],
                'ratio': None}
    d = pairs[:, 0] - pairs[:, 1]
    mean_a, mean_b = float(pairs[:, 0].mean()), float(pairs[:, 1].mean())
    return {'n_finite': int(len(pairs)), 'mean_a': mean_a, 'mean_b': mean_b, 'difference': float(d.mean()),
            'ci95': bootstrap_ci(d, rng), 'ratio': mean_a / mean_b if mean_b else None}


def compare(spec, rows: list) -> list:
    """The ``report.compare`` entries (module docstring), [] without one."""
    c = spec.report.get('compare')
    if not c:
        return []
    rng = np.random.default_rng([spec.seed, 11])
    groups = group_rows(rows)
    out = []
    for g, point in enumerate(spec.grid_points):
        a = groups.get((g, c['combo']), {})
        for other in c['against']:
            b = groups.get((g, other), {})
            for metric in c['metrics']:
                res = paired(a, b, metric)
                out.append({'grid_point': g, 'grid': point, 'combo': c['combo'], 'against': other,
                            'metric': metric, 'unit': unit(metric), 'n': res['n'],
                            'fraction_lower': res['fraction'], 'ci95_fraction': res['ci95'],
                            'verdict': WORDS[verdict(res['ci95'])], **_difference(a, b, metric, rng)})
    return out


def _num(v, digits=3) -> str:
    return '-' if v is None or (isinstance(v, float) and not math.isfinite(v)) else f'{v:.{digits}g}'


def compare_markdown(entries: list, name, point) -> list:
    """STUDY.md lines: a wins/loses table per grid point, then one counted sentence."""
    if not entries:
        return []
    who = name(entries[0]['combo'])
    lines = ['', f'## Where {who} wins and where it loses', '',
             f'Sample by sample against each opponent: the fraction of samples {who} is lower '
             '(Wilson 95 % CI; "wins" when the whole CI is above 1/2, "loses" below), and by how '
             'much: the mean difference (bootstrap 95 % CI) and the ratio of the means.']
    last = None
    for e in entries:
        if e['grid_point'] != last:
            last = e['grid_point']
            lines += ['', f'### {point(e["grid"])}', '',
                      f'| against | metric | {who} | opponent | difference (95 % CI) | ratio | '
                      'lower in (95 % CI) | verdict |',
                      '| --- | --- | --- | --- | --- | --- | --- | --- |']
        u = e['unit']
        lines.append(f'| {name(e["against"])} | {e["metric"]} [{u}] | {_num(e["mean_a"])} | {_num(e["mean_b"])} | '
                     f'{_num(e["difference"])} ({_num(e["ci95"][0])}, {_num(e["ci95"][1])}) | '
                     f'{_num(e["ratio"])} | {_num(e["fraction_lower"])} ({_num(e["ci95_fraction"][0])}, '
                     f'{_num(e["ci95_fraction"][1])}) | {e["verdict"]} |')
    counts = {v: sum(e['verdict'] == v for e in entries) for v in ('wins', 'loses', 'undecided')}
    lines += ['', f'{who}: {counts["wins"]} wins, {counts["loses"]} losses, {counts["undecided"]} '
              f'undecided, of {len(entries)} grid point x opponent x metric comparisons.']
    return lines

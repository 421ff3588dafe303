"""A study's summary.json and STUDY.md: distributions, paired comparisons, the paper's claims.

Each claim of the paper (section 4, Tables 3-5) that the study's combos can test is
judged at every grid point over the distribution: the fraction of samples in which it
holds, sample by sample (paired design), with its Wilson 95 % CI; it "holds" where the
whole CI lies above one half, "fails" where it lies below, and is "undecided" otherwise.
"""
from __future__ import annotations

import math
from pathlib import Path

from diffbot_interception.core.combos import HPTC, LOS, NAMES, REF, TVR
from diffbot_interception.studies.compare import compare, compare_markdown, unit
from diffbot_interception.studies.stats import SUMMARY, group_rows, paired, paired_table, summarize_groups, verdict

#: (id, text, metric, higher is the claim, the claimed combo, the combos it is compared with)
CLAIMS = (
    ('lowest_J_own', 'θ_TVR + FOSMC has a lower J_ITSE (own θ_e) than the other FOSMC '
     'strategies (Table 3)', 'J_itse_own', False, TVR, (REF, LOS)),
    ('fastest', 'θ_TVR + FOSMC converges fastest (Table 5)', 'T_c', False, TVR, (REF, LOS, HPTC)),
    ('smoothest', 'θ_TVR + FOSMC has the smoothest control signal (lower total variation '
     'of ω_c)', 'w_total_variation', False, TVR, (REF, LOS, HPTC)),
    ('deviates_more', 'θ_TVR + FOSMC deviates more than θ_r (FOSMC, HPTC) under the '
     'perturbation (peak position error in the window)', 'peak_during_position', True, TVR,
     (REF, HPTC)),
    ('energy', 'θ_TVR + FOSMC is the most energy-efficient (wheel work; the paper gives no '
     'number)', 'energy_total', False, TVR, (REF, LOS, HPTC)),
    ('equal_terms', 'not a paper claim: θ_TVR + FOSMC has a lower J_ITSE on equal terms '
     '(θ_e = θ_r - θ)', 'J_itse_pose', False, TVR, (REF, LOS, HPTC)),
)


def judge_claims(spec, rows: list) -> list:
    """Every claim the combos allow, at every grid point, against each compared combo."""
    keys = {c.key for c in spec.combos}
    groups = group_rows(rows)
    out = []
    for cid, text, metric, higher, who, others in CLAIMS:
        if who not in keys:
            continue
        for g, point in enumerate(spec.grid_points):
            for other in (o for o in others if o in keys):
                res = paired(groups.get((g, who), {}), groups.get((g, other), {}), metric, higher)
                out.append({'claim': cid, 'text': text, 'metric': metric, 'grid_point': g,
                            'grid': point, 'combo': who, 'against': other, 'n': res['n'],
                            'fraction_holds': res['fraction'], 'ci95': res['ci95'],
                            'verdict': verdict(res['ci95'])})
    return out


def measures(spec) -> tuple:
    """(column, unit, meaning) of the distributions reported: ``report.measures`` or SUMMARY."""
    names = spec.report.get('measures')
    meaning = {m: text for m, _, text in SUMMARY}
    return tuple((m, unit(m), meaning.get(m, m)) for m in names) if names else SUMMARY


def build_summary(spec, rows: list, timing: dict) -> dict:
    """The summary.json document."""
    pairs = tuple(spec.report.get('paired', ('J_itse_pose', 'J_itse_own', 'T_c')))
    return {'spec': str(spec.path), 'digest': spec.digest(), 'samples': spec.samples,
            'seed': spec.seed, 'combos': [c.key for c in spec.combos],
            'random': {k: {d: v} for k, (d, v) in spec.random.items()}, 'grid': spec.grid,
            'fixed': spec.fixed, 'rows': len(rows), 'measures': [list(m) for m in measures(spec)],
            'groups': summarize_groups(spec, rows, measures(spec)),
            'paired': paired_table(spec, rows, pairs), 'claims': judge_claims(spec, rows),
            'compare': compare(spec, rows), 'timing': timing,
            'notes': {'ci95': 'bootstrap (1000 resamples, percentile) CI of the mean; paired '
                      'fractions: Wilson score CI', 'diverged': 'left out of distributions, '
                      'lose every paired comparison'}}


def _num(v, digits=4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return '-'
    return f'{v:.{digits}g}'


def _value(key: str, v) -> str:
    if key == 'path.file':  # a waypoints file: its name says which path
        return Path(v).stem if v else '(none)'
    return f'{v:g}' if isinstance(v, (int, float)) else str(v)


def _point(point: dict) -> str:
    return ', '.join(f'{k} = {_value(k, v)}' for k, v in point.items()) or 'all samples'


def _name(key: str) -> str:
    return NAMES.get(key, key)


def _groups_md(summary: dict) -> list:
    shown = [tuple(m) for m in summary.get('measures', SUMMARY)][:4]
    head = ('| combo | n | diverged | ' + ' | '.join(f'{m} [{u}] mean (95 % CI); q50'
                                                    for m, u, _ in shown) + ' |')
    lines = []
    by_point: dict = {}
    for grp in summary['groups']:
        by_point.setdefault(grp['grid_point'], []).append(grp)
    for _g, groups in by_point.items():
        lines += ['', f'### {_point(groups[0]["grid"])}', '', head,
                  '|' + ' --- |' * (3 + len(shown))]
        for grp in groups:
            cells = []
            for m, _, _ in shown:
                d = grp['metrics'][m]
                cells.append(f'{_num(d["mean"])} ({_num(d["ci95"][0])}, {_num(d["ci95"][1])}); '
                             f'{_num(d["q50"])}' + (f' [n = {d["n"]}]' if m == 'T_c' else ''))
            lines.append(f'| {_name(grp["combo"])} | {grp["n"]} | {grp["n_diverged"]} | '
                         + ' | '.join(cells) + ' |')
    return lines


def _claims_md(summary: dict) -> list:
    if not summary['claims']:
        return ['', 'No paper claim can be judged with these combos.']
    lines = ['', '| claim | grid point | against | holds in (95 % CI) | verdict |',
             '| --- | --- | --- | --- | --- |']
    for c in summary['claims']:
        frac = c['fraction_holds']
        lines.append(f'| {c["text"]} | {_point(c["grid"])} | {_name(c["against"])} | '
                     f'{_num(frac, 3)} ({_num(c["ci95"][0], 3)}, {_num(c["ci95"][1], 3)}) | '
                     f'{c["verdict"]} |')
    counts = {v: sum(c['verdict'] == v for c in summary['claims']) for v in ('holds', 'fails', 'undecided')}
    lines += ['', f'Verdicts: {counts["holds"]} hold, {counts["fails"]} fail, '
              f'{counts["undecided"]} undecided (of {len(summary["claims"])} claim x grid point '
              'x opponent comparisons).']
    return lines


def study_markdown(summary: dict, figures: list) -> str:
    """STUDY.md: setup, distributions per grid point, paired comparisons, claims, figures."""
    varied = [f'`{k}` ~ {d}{v}' for k, dv in summary['random'].items() for d, v in dv.items()]
    varied += [f'`{k}` on the grid {v}' for k, v in summary['grid'].items()]
    t = summary['timing']
    lines = [f'# Study: {summary["spec"]}', '',
             f'{summary["samples"]} samples (seed {summary["seed"]}) x {len(summary["combos"])} '
             f'combos x {len(summary["groups"]) // max(1, len(summary["combos"]))} grid points = '
             f'{summary["rows"]} runs in {t.get("wall_seconds", 0):.1f} s '
             f'({t.get("executor", "local")}). Every combo sees the same draws (paired design).',
             '', 'Varied: ' + ('; '.join(varied) or 'nothing') + '.',
             'Fixed: ' + (', '.join(f'`{k}` = {v}' for k, v in summary['fixed'].items()) or 'none') + '.',
             '', '## Distributions', '',
             'Means with a bootstrap 95 % CI, medians; diverged runs are counted apart.']
    lines += _groups_md(summary)
    lines += compare_markdown(summary.get('compare', []), _name, _point)
    lines += ['', "## The paper's claims, judged sample by sample", '',
              'Fraction of samples in which the claim holds against one opponent, with its '
              'Wilson 95 % CI: "holds" when the whole CI is above 1/2, "fails" when below.']
    lines += _claims_md(summary)
    lines += ['', '## Paired comparisons', '', '| grid point | a | b | metric | a lower in (95 % CI) |',
              '| --- | --- | --- | --- | --- |']
    for p in summary['paired']:
        lines.append(f'| {_point(p["grid"])} | {_name(p["a"])} | {_name(p["b"])} | {p["metric"]} | '
                     f'{_num(p["fraction_a_lower"], 3)} ({_num(p["ci95"][0], 3)}, '
                     f'{_num(p["ci95"][1], 3)}) |')
    if figures:
        lines += ['', '## Figures', ''] + [f'![{f}]({f})' for f in figures]
    return '\n'.join(lines) + '\n'

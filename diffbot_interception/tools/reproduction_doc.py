"""Text and markdown of ``diffbot reproduce``: the printed summary and REPRODUCTION.md.

Only formats the document that :mod:`.reproduction` computed; the paper's values come
from :mod:`.paper_values` and are labelled as the paper's.
"""
from __future__ import annotations

from pathlib import Path

from diffbot_interception.core.combos import HPTC, KEYS, LOS, NAMES, REF, TVR
from diffbot_interception.tools import paper_values as paper
from diffbot_interception.tools.reproduction import TRANSIENT, fmt_value

# --- text output ---------------------------------------------------------------------------

def summary_text(doc) -> str:
    """Printed summary: Tables 3-5 in one block and the claims' verdicts (first seed)."""
    first = doc['per_seed'][0]
    ev = first['evaluation']
    lines = [f'{"combination":<16}{"tuned values":<56}{"J_own":>10}{"J_pose":>10}{"T_c [s]":>9}'
             f'{"paper J":>9}{"paper T_c":>10}']
    for key in KEYS:
        r = ev[key]['tuned']
        vals = ' '.join(f'{n}={v:.4g}' for n, v in r['values'].items())
        s, c = key.split('+')
        lines.append(f'{NAMES[key]:<16}{vals:<56}{fmt_value(r["J_own"]):>10}{fmt_value(r["J_pose"]):>10}'
                     f'{fmt_value(r["T_c"], 3):>9}{paper.paper_J(s, c):>9.4g}'
                     f'{paper.TABLE5[(s, c)]:>10.3g}')
    lines.append('(J: unperturbed, T = %g s; T_c from the perturbed run; "paper": the paper\'s '
                 'published values)' % doc['setup']['evaluation']['duration'])
    lines.append('')
    n = len(doc['per_seed'])
    for c in first['claims']['tuned']:
        held = doc['claims_held'][c['id']]
        tail = f'  [seed {first["seed"]}; holds for {held} of {n} seeds]' if n > 1 else ''
        lines.append(f'{"HOLDS        " if c["holds"] else "DOES NOT HOLD"}  {c["claim"]}{tail}')
    t = doc['timing']
    lines.append(f'\ntiming: {t["wall_seconds"]:.1f} s wall, {t["tuning_simulations"]} tuning '
                 f'simulations in {t["tuning_seconds"]:.1f} s '
                 f'({t["tuning_sims_per_second"]:.0f} sims/s)')
    return '\n'.join(lines)


def _row(cells) -> str:
    """One markdown table row; a '|' inside a cell is escaped."""
    return '| ' + ' | '.join(str(c).replace('|', '\\|') for c in cells) + ' |'


def _table(header, rows) -> list:
    return [_row(header), _row(['---'] * len(header))] + [_row(r) for r in rows]


def _md_table3(ev) -> list:
    rows = []
    for key in (REF, LOS, TVR):
        t, pg, pp = ev[key]['tuned'], ev[key]['paper_gains'], paper.TABLE3[key.split('+')[0]]
        rows.append([NAMES[key].split(' +')[0], fmt_value(t['values']['g1'], 6), fmt_value(t['values']['g2'], 6),
                     fmt_value(t['J_own']), fmt_value(t['J_pose']), fmt_value(pg['J_own']), fmt_value(pg['J_pose']),
                     pp['g1'], pp['g2'], pp['J']])
    return ['### Table 3: optimal FOSMC gains', ''] + _table(
        ['θ_d', 'g1 (ours)', 'g2 (ours)', 'J_own (ours)', 'J_pose (ours)',
         'J_own, config gains', 'J_pose, config gains', 'g1 (paper)', 'g2 (paper)', 'J (paper)'],
        rows)


def _md_table4(ev) -> list:
    names = ('gamma1', 'gamma2', 't_p', 'g1', 'g2')
    t, pg = ev[HPTC]['tuned'], ev[HPTC]['paper_gains']
    rows = [['ours (tuned)'] + [fmt_value(t['values'][n], 6) for n in names]
            + [fmt_value(t['J_own']), fmt_value(t['J_pose'])],
            ['config gains, our simulator'] + [fmt_value(pg['values'][n], 6) for n in names]
            + [fmt_value(pg['J_own']), fmt_value(pg['J_pose'])],
            ['paper'] + [paper.TABLE4[n] for n in names] + [paper.TABLE4['J'], '-']]
    return ['### Table 4: optimal HPTC parameters with θ_d1 = θ_r', ''] + _table(
        ['', 'γ1', 'γ2', 't_p [s]', 'g1', 'g2', 'J_own', 'J_pose'], rows)


def _md_table5(ev) -> list:
    rows = [[NAMES[k], fmt_value(ev[k]['tuned']['T_c'], 3), fmt_value(ev[k]['tuned']['T_c_pose'], 3),
             fmt_value(ev[k]['paper_gains']['T_c'], 3), paper.TABLE5[tuple(k.split('+'))]] for k in KEYS]
    return ['### Table 5: convergence time T_c [s]', ''] + _table(
        ['combination', 'T_c (ours, tuned)', 'T_c with θ_r − θ (ours, tuned)',
         'T_c, config gains', 'T_c (paper)'], rows)


def _md_claims(doc) -> list:
    first = doc['per_seed'][0]
    n = len(doc['per_seed'])
    rows = []
    for c, c_cfg in zip(first['claims']['tuned'], first['claims']['paper_gains']):
        verdict = '**holds**' if c['holds'] else '**does not hold**'
        if n > 1:
            held = doc['claims_held'][c['id']]
            verdict += f' for seed {first["seed"]}; holds for {held} of {n} seeds'
        rows.append([c['claim'], verdict, c['rule'], c['numbers'],
                     'holds' if c_cfg['holds'] else 'does not hold', c['paper']])
    return ['## The paper\'s claims, checked on our numbers', '',
            'Decided from the tuned runs of the first seed (T_c, peaks and signals from the '
            'perturbed runs, J unperturbed); "config gains" repeats the check with the gains '
            'of the config file (the paper\'s Tables 3-4) in our simulator.', ''] + _table(
        ['claim (paper)', 'verdict (ours, tuned)', 'decided by', 'our numbers (tuned)',
         'with config gains', 'paper\'s numbers'], rows)


def _md_effort(ev) -> list:
    rows = []
    for key in KEYS:
        for src in ('tuned', 'paper_gains'):
            r = ev[key][src]
            e, pk = r['effort'], r['peak_error']['during']
            rows.append([NAMES[key], 'tuned' if src == 'tuned' else 'config',
                         fmt_value(e['v_peak']), fmt_value(e['w_peak']), fmt_value(e['v_integral']),
                         fmt_value(e['w_integral']),
                         fmt_value(e['v_total_variation']), fmt_value(e['w_total_variation']),
                         fmt_value(r['transient_tv']['v']), fmt_value(r['transient_tv']['w']),
                         fmt_value(pk['x_e'], 3), fmt_value(pk['y_e'], 3), fmt_value(pk['theta_e'], 3),
                         fmt_value(r['J_own_perturbed']), r['guard_activations']])
    return ['## Control effort and oscillation (perturbed runs)', '',
            f'|v|max, |ω|max: peak command; ∫|v|, ∫|ω|: integral of |command| over the run; '
            f'TV: total variation Σ|Δcommand| (oscillation) over the run and over the transient '
            f'[0, {TRANSIENT:g}) s; peaks: max |error| during the perturbation window; '
            'guards: control steps where a singularity floor acted.', ''] + _table(
        ['combination', 'gains', '|v|max [m/s]', '|ω|max [rad/s]', '∫|v| [m]', '∫|ω| [rad]',
         'TV(v) [m/s]', 'TV(ω) [rad/s]', f'TV(v) 0-{TRANSIENT:g}s', f'TV(ω) 0-{TRANSIENT:g}s',
         '|x_e| win [m]', '|y_e| win [m]', '|θ_e| win [rad]', 'J_own perturbed', 'guards'], rows)


def _md_figures(doc) -> list:
    if not doc['figures']:
        return []
    lines = ['## Figures (like the paper\'s 6-9, with the perturbation)', '']
    for src, title in (('tuned', 'our tuned gains'), ('paper_gains', 'the config\'s (paper\'s) gains')):
        lines.append(f'### With {title}')
        lines.append('')
        lines += [f'![{Path(f).stem}]({f})' for f in doc['figures'][src]]
        lines.append('')
    return lines


def _md_spread(doc) -> list:
    if not doc['spread']:
        return []
    rows = []
    for key, stats in doc['spread'].items():
        for name, s in stats.items():
            rows.append([NAMES[key], name, fmt_value(s['mean']), fmt_value(s['std']), fmt_value(s['min']),
                         fmt_value(s['max']),
                         s['n'], s['never']])
    n = len(doc['per_seed'])
    return [f'## Spread over {n} tuning seeds {doc["setup"]["seeds"]}', '',
            'The paper reports one PSO run; tuned values, J (unperturbed) and T_c of each seed\'s '
            'tuned gains; statistics over the finite values (n), "never": seeds whose T_c never '
            'came or whose run diverged.', ''] + _table(
        ['combination', 'quantity', 'mean', 'std', 'min', 'max', 'n', 'never'], rows) + ['']


def _md_pso(first) -> list:
    rows = []
    for key, st in first['stages'].items():
        bounds = ', '.join(f'{n} ∈ [{lo:g}, {hi:g}]' for n, (lo, hi) in st['bounds'].items())
        rows.append([2 if key == HPTC else 1, NAMES[key], bounds, st['iterations'],
                     st['simulations'], st['stop_reason'], f'{st["seconds"]:.1f}',
                     fmt_value(st['J_tuning']), ', '.join(st['at_bound']) or '-'])
    return ['### The PSO runs', ''] + _table(
        ['stage', 'combination', 'bounds', 'iterations', 'simulations', 'stop', 'time [s]',
         'J (tuning)', 'at a bound'], rows)


def _md_differences(doc) -> list:
    m, ev = doc['setup']['model'], doc['per_seed'][0]['evaluation']
    tun, evs = doc['setup']['tuning'], doc['setup']['evaluation']
    guards = ', '.join(f'{NAMES[k]} {ev[k]["tuned"]["guard_activations"]}' for k in KEYS)
    bound_hits = [f'{NAMES[k]}: {", ".join(st["at_bound"])}'
                  for k, st in doc['per_seed'][0]['stages'].items() if st['at_bound']]
    items = [
        f'**Reference heading.** Eq. (29) writes θ_r = ω_d t but gives θ_r(0) = π/2 and '
        'x_r(0) = 4 m: both cannot hold, and θ_r = ω_d t would point along the radius, which a '
        'unicycle cannot follow. The reference is a unicycle driving (v_d, ω_d) from (x, y, θ) = '
        f'({m["ref_pose0"][0]:g} m, {m["ref_pose0"][1]:g} m, {m["ref_pose0"][2]:.4g} rad): a '
        'circle of radius v_d/ω_d about the origin, θ_r = ω_d t + π/2 (the tangent).',
        '**Desired orientations.** The paper\'s eqs. (11)-(18) are missing from its text; from its '
        'description θ_TR = atan2(y_r − y, x_r − x) and θ_TVR points at a virtual reference '
        f'T_h = {m["T_h"]:g} s ahead ({m["prediction"]} prediction). The paper gives no T_h; it '
        'is not tuned here (the paper tunes only g1, g2 for θ_TVR).',
        f'**Singularity floor.** Table 2\'s λ = {tuple(m["lambda"])} violate the paper\'s condition '
        '(24): det B_0σ = λ1(λ2 x_e + λ3) vanishes at x_e = −λ3/λ2, which the scenario crosses '
        f'early on. |λ2 x_e + λ3| is floored at {m["singularity_floor"]:g} (λ2 schedule '
        f'"{m["lambda2_schedule"]}"); control steps where the floor acted in the tuned, perturbed '
        f'runs: {guards}.',
        f'**HPTC guards and φ_e.** In (25)-(26) |x_e| is floored at {m["eps_x"]:g} m and t_p − t at '
        f'{m["eps_t"]:g} s so no division gives inf/NaN. Table 2\'s "φ_e = 0.2" is read as the '
        f'boundary layer of the hybrid\'s FOSMC phase (hptc.phi = {m["hptc_phi"]:g}): φ_e cannot '
        'be a constant heading error.',
        f'**Dynamic controller gains.** The inner velocity loop uses k_v = {m["k_v"]:g} 1/s and '
        f'k_w = {m["k_w"]:g} 1/s; the paper gives none.',
        f'**Integration.** Explicit Euler at dt_plant = {m["dt_plant"]:g} s with the control law '
        f'sampled every {m["dt_control"]:g} s, instead of Simulink (solver not stated).',
        '**PSO.** MATLAB\'s particleswarm as its code does it: W doubled (stall counter < 2) or '
        'halved (> 5) after every iteration, not only after improving ones as the MathWorks page '
        'words it; a neighbourhood includes the particle. The paper gives no search bounds; '
        'ours are listed above and hold all of its values. The config\'s (paper\'s) gains are the '
        'first particle of the initial swarm. '
        + (f'Tuned values within 1 % of the range from a bound: {"; ".join(bound_hits)}; the '
           'optimum there may lie outside the bounds, so those values depend on them.'
           if bound_hits else
           'No tuned value lies at a bound.'),
        f'**Cost horizon.** J_ITSE over T = {tun["duration"]:g} s (the paper does not state T), as '
        'left rectangle sums at the control period, tuned with the strategy\'s own θ_e as the '
        'paper; J_pose (θ_e = θ_r − θ) is added to compare strategies on equal terms.',
        f'**T_c definition.** The earliest t after which max(|x_e|, |y_e|, |θ_e|) < '
        f'{evs["eps_c"]:g} until the perturbation opens at {evs["perturbation_window"][0]:g} s; '
        'the paper read T_c off its Figures 7-8 with no threshold stated. Its text also says '
        '"the second strategy achieved the lowest convergence time" while its Table 5 gives the '
        'second strategy the longest (3 s); the claims above follow Table 5.',
    ]
    limits = doc['setup'].get('limits') or {'set': 'none', 'values': {}}
    if limits['values']:
        items.insert(0, f'**Limits "{limits["set"]}".** Tuning and evaluation ran with actuator '
                     'and command limits a robot of Table 1\'s size could have (the paper has '
                     'none): ' + ', '.join(f'{k} = {v:g}' if isinstance(v, (int, float)) else f'{k} = {v}'
                                   for k, v in limits['values'].items())
                     + ' (derivation in tools/limits.py and the README).')
    if doc['setup']['quick']:
        items.insert(0, '**--quick.** This report used a smoke-test budget (tuning over '
                     f'{tun["duration"]:g} s, swarm {tun["pso"]["swarm_size"]}, '
                     f'{tun["pso"]["max_iterations"]} iterations): its numbers are not a reproduction.')
    return ['## What differs from the paper\'s setup, and why', ''] + [f'- {i}' for i in items] + ['']


def reproduction_markdown(doc) -> str:
    """REPRODUCTION.md from the reproduction document (every number from ``doc``)."""
    s, t = doc['setup'], doc['timing']
    first = doc['per_seed'][0]
    ev = first['evaluation']
    pso = s['tuning']['pso']
    window = s['evaluation']['perturbation_window']
    lines = [
        '# Reproduction: interception-based reference for differential-drive robots', '',
        f'Created {doc["created"]} by `diffbot reproduce` from `{s["config"]}`; seeds {s["seeds"]} '
        f'(tables show seed {first["seed"]}); {t["wall_seconds"]:.1f} s wall, '
        f'{t["tuning_simulations"]} tuning simulations '
        f'({t["tuning_sims_per_second"]:.0f} sims/s).', '',
    ]
    if s['quick']:
        lines += ['> **--quick run: smoke-test budget, the numbers below are not a '
                  'reproduction.**', '']
    lines += [
        '## Setup', '',
        f'- Tuning (paper section 3.5, two stages): J_ITSE (27) with the strategy\'s own θ_e, '
        f'T = {s["tuning"]["duration"]:g} s, **without** the perturbation; PSO as MATLAB\'s '
        f'particleswarm ({", ".join(f"{k} {v}" for k, v in pso.items())}).',
        f'- Evaluation: the four combinations **with** the perturbation (30) in '
        f'[{window[0]:g}, {window[1]:g}] s '
        f'over T = {s["evaluation"]["duration"]:g} s; J_own and J_pose in Tables 3-4 are of '
        'the unperturbed run (the tuning cost at the full horizon).',
        '- Columns marked **(paper)** or rows **paper** are the paper\'s published values, '
        'copied from it; "config gains" are the gains of the config file (the paper\'s '
        'Tables 3-4) run in our simulator; every other number is computed by this run.', '',
        f'## Tables 3-5 (seed {first["seed"]})', '',
    ]
    lines += _md_table3(ev) + [''] + _md_table4(ev) + [''] + _md_table5(ev) + [''] + _md_pso(first)
    lines += [''] + _md_claims(doc) + [''] + _md_effort(ev) + [''] + _md_figures(doc)
    lines += _md_spread(doc) + _md_differences(doc)
    lines += ['## Files', '',
              '- `reproduction.json`: everything above, per seed (PSO histories included).',
              '- `metrics.json`: the perturbed evaluation runs (format of diffbot simulate).',
              '- `figures/`, `figures_config_gains/`: PNG figures.', '']
    return '\n'.join(lines)

"""The paper's two-stage PSO tuning and comparison (the library of ``diffbot reproduce``).

Stage 1 tunes FOSMC's g1, g2 for each desired orientation (Table 3); stage 2 tunes the
hybrid prescribed-time controller's gamma1, gamma2, t_p, g1, g2 with theta_d1 = theta_r
(Table 4); the cost is J_ITSE with the strategy's own theta_e over the scenario without
the perturbation.  Then the four combinations run WITH the perturbation (30), with our
tuned gains and with the config's (the paper's) gains, and ``REPRODUCTION.md``,
``reproduction.json``, ``metrics.json`` and the figures are written.  Every number of
ours is computed here; the paper's come from :mod:`.paper_values` and are labelled so.

Reference: paper section 4 (Tables 3-5, Figures 6-9); DESIGN.md section 3.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from diffbot_interception.core.combos import HPTC, KEYS, LOS, NAMES, REF, TVR
from diffbot_interception.core.combos import PAPER_COMBOS as COMBOS
from diffbot_interception.tools import paper_values as paper
from diffbot_interception.tools import tuning
from diffbot_interception.tools.limits import LIMIT_SETS

TRANSIENT = 2.0  # [s] end of the transient window of the smoothness claim
QUICK = {'duration': 2.0, 'swarm': 6, 'max_iterations': 4}

# --- tuning and evaluation -------------------------------------------------------------

def tune_seed(base, seed: int, quick: bool) -> dict:
    """Both stages for one seed: ``{combo key: TuneOutcome}``."""
    out = {}
    for (strategy, controller), key in zip(COMBOS, KEYS):
        bounds = tuning.parse_bounds(None, strategy, controller)
        d = len(bounds.names)
        options = (tuning.pso_options(d, QUICK['swarm'], QUICK['max_iterations']) if quick
                   else tuning.pso_options(d))
        cfg = tuning.combo_config(base, strategy, controller, perturb=False,
                                  duration=QUICK['duration'] if quick else None)
        stage = 2 if controller == 'hptc' else 1
        out[key] = tuning.run_tune(cfg, bounds, variant='own', seed=seed, options=options,
                                   progress_label=f'seed {seed} stage {stage} {key}')
    return out


def evaluate(base, key: str, names, values, config_path):
    """One combination with ``values`` of ``names``: (record, metrics entry, RunSeries).

    J_own/J_pose: unperturbed over the config's duration (Tables 3-4); everything else
    from the run with the perturbation (30); transient total variation over [0, 2) s.
    """
    from diffbot_interception.core.metrics import control_effort
    from diffbot_interception.core.simulate import simulate
    from diffbot_interception.tools.simulation import simulate_combo
    strategy, controller = key.split('+')
    cfg = tuning.apply_values(tuning.combo_config(base, strategy, controller), names, values)
    calm = simulate(cfg.replace(**{'perturbation.enabled': False}), record=False)
    entry, series = simulate_combo(cfg.replace(**{'perturbation.enabled': True}), strategy,
                                   controller, config_path)
    during = entry['peak_error']['during']
    m = series.t < TRANSIENT
    tv = control_effort(series.t[m], series.cmd[m])
    finite = [v for v in during.values() if v is not None]
    record = {
        'values': dict(zip(names, map(float, values))),
        'J_own': _finite_or_inf(calm.J_own[0], calm.diverged[0]),
        'J_pose': _finite_or_inf(calm.J_pose[0], calm.diverged[0]),
        'J_own_perturbed': entry['J_itse_own'], 'J_pose_perturbed': entry['J_itse_pose'],
        'T_c': entry['T_c'], 'T_c_pose': entry['T_c_pose'],
        'peak_during': max(finite) if finite else math.nan, 'peak_error': entry['peak_error'],
        'effort': entry['control_effort'],
        'transient_tv': {'v': tv['v_total_variation'], 'w': tv['w_total_variation']},
        'guard_activations': entry['guard_activations'], 'diverged': entry['diverged'],
    }
    return record, entry, series


def _finite_or_inf(value, diverged) -> float:
    value = float(value)
    return value if math.isfinite(value) and not diverged else math.inf


def evaluate_seed(base, outcomes, config_path, seed):
    """Evaluation runs of one seed: records ``{key: {'tuned', 'paper_gains'}}``, the
    metrics entries and the RunSeries ``{'tuned': [...], 'paper_gains': [...]}``."""
    records, entries, series = {}, [], {'tuned': [], 'paper_gains': []}
    for key in KEYS:
        o = outcomes[key]
        names = o.bounds.names
        strategy, controller = key.split('+')
        start = tuning.current_values(tuning.combo_config(base, strategy, controller), names)
        records[key] = {}
        for source, values in (('tuned', o.x), ('paper_gains', start)):
            rec, entry, run = evaluate(base, key, names, values, config_path)
            records[key][source] = rec
            entry.update(source='reproduce', gains_source=source, seed=seed,
                         label=f'{key} ({"tuned" if source == "tuned" else "config gains"})')
            entries.append(entry)
            series[source].append(run)
    return records, entries, series


# --- the paper's claims, decided on our numbers ----------------------------------------

def _num(v) -> float:
    """NaN/None (never converged, missing) as +inf so that it never wins 'lowest'."""
    return math.inf if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


def _lowest(values: dict, key: str) -> bool:
    return all(_num(values[key]) < _num(v) for k, v in values.items() if k != key)


def _highest(values: dict, key: str) -> bool:
    return all(_num(values[key]) > _num(v) for k, v in values.items() if k != key)


def _fmt_values(label: str, values: dict, unit: str = '') -> str:
    cells = ', '.join(f'{NAMES[k]} {fmt_value(v)}' for k, v in values.items())
    return f'{label}{unit}: {cells}'


def fmt_value(v, digits=4) -> str:
    v = _num(v)
    return '∞/never' if math.isinf(v) else f'{v:.{digits}g}'


def claims(rec: dict) -> list:
    """The paper's qualitative claims, each ``{id, claim, holds, numbers, rule, paper}``;
    ``rec`` is ``{combo key: record}`` of one gain source."""
    J = {k: rec[k]['J_own'] for k in KEYS}
    Jp = {k: rec[k]['J_pose'] for k in KEYS}
    Tc = {k: rec[k]['T_c'] for k in KEYS}
    tv_v = {k: rec[k]['transient_tv']['v'] for k in KEYS}
    tv_w = {k: rec[k]['transient_tv']['w'] for k in KEYS}
    peak = {k: rec[k]['peak_during'] for k in (TVR, REF, HPTC)}
    p_J = {k: paper.paper_J(*k.split('+')) for k in KEYS}
    p_T = {k: paper.TABLE5[tuple(k.split('+'))] for k in KEYS}
    return [
        dict(id='lowest_J', claim='θ_TVR + FOSMC has the lowest J_ITSE of the four (Tables 3-4)',
             holds=_lowest(J, TVR), rule='J_own(θ_TVR) < J_own of each other combination',
             numbers=_fmt_values('J_own', J), paper=_fmt_values('J', p_J)),
        dict(id='lowest_J_pose', claim='… and on equal terms: lowest J with θ_e = θ_r − θ '
             '(our check, not in the paper)', holds=_lowest(Jp, TVR),
             rule='J_pose(θ_TVR) < J_pose of each other combination',
             numbers=_fmt_values('J_pose', Jp), paper='not reported'),
        dict(id='fastest', claim='θ_TVR + FOSMC converges fastest (Table 5)', holds=_lowest(Tc, TVR),
             rule='T_c(θ_TVR) < T_c of each other combination',
             numbers=_fmt_values('T_c', Tc, ' [s]'), paper=_fmt_values('T_c', p_T, ' [s]')),
        dict(id='smoothest', claim='θ_TVR + FOSMC has the smoothest control signals in the '
             'transient (Figure 9)', holds=_lowest(tv_v, TVR) and _lowest(tv_w, TVR),
             rule=f'total variation of v_c AND of ω_c over [0, {TRANSIENT:g}) s lowest',
             numbers=_fmt_values('TV(v_c)', tv_v, ' [m/s]') + '; '
             + _fmt_values('TV(ω_c)', tv_w, ' [rad/s]'), paper='Figure 9, no numbers'),
        dict(id='deviates_more', claim='under the perturbation θ_TVR + FOSMC deviates more than '
             'θ_r + FOSMC and θ_r + HPTC (Figure 7)',
             holds=_num(peak[TVR]) > max(_num(peak[REF]), _num(peak[HPTC])),
             rule='peak max(|x_e|, |y_e|, |θ_e|) during the perturbation window larger',
             numbers=_fmt_values('peak', peak), paper='Figure 7, no numbers'),
        dict(id='los_worst', claim='θ_TR + FOSMC (line of sight) is the worst: highest J and '
             'longest T_c (Tables 3, 5)', holds=_highest(J, LOS) and _highest(Tc, LOS),
             rule='J_own(θ_TR) highest AND T_c(θ_TR) longest',
             numbers=_fmt_values('J_own', J) + '; ' + _fmt_values('T_c', Tc, ' [s]'),
             paper=_fmt_values('J', p_J) + '; ' + _fmt_values('T_c', p_T, ' [s]')),
    ]


# --- statistics over seeds ---------------------------------------------------------------

def spread(per_seed: list) -> dict:
    """Mean, std, min, max over seeds of each tuned value, J_own, J_pose and T_c."""
    out = {}
    for key in KEYS:
        recs = [s['evaluation'][key]['tuned'] for s in per_seed]
        series = {n: [r['values'][n] for r in recs] for n in recs[0]['values']}
        series.update(J_own=[r['J_own'] for r in recs], J_pose=[r['J_pose'] for r in recs],
                      T_c=[_num(r['T_c']) for r in recs])
        out[key] = {n: _stats(v) for n, v in series.items()}
    return out


def _stats(values) -> dict:
    """Mean, sample std, min, max of the finite values; ``n`` of them, ``never`` the rest
    (a T_c that never came, a diverged J)."""
    a = np.asarray(values, dtype=float)
    f = a[np.isfinite(a)]
    if f.size == 0:
        return {'mean': math.nan, 'std': math.nan, 'min': math.nan, 'max': math.nan,
                'n': 0, 'never': int(a.size)}
    return {'mean': float(f.mean()), 'std': float(f.std(ddof=1)) if f.size > 1 else 0.0,
            'min': float(f.min()), 'max': float(f.max()), 'n': int(f.size),
            'never': int(a.size - f.size)}


# --- the command --------------------------------------------------------------------------

def stage_summary(outcomes: dict) -> dict:
    return {k: {'bounds': o.bounds.as_dict(), 'values': o.values, 'J_tuning': o.fun,
                'start': dict(zip(o.bounds.names, map(float, o.start))),
                'at_bound': at_bound(o), 'iterations': o.result.iterations,
                'simulations': o.result.evaluations, 'stop_reason': o.result.stop_reason,
                'seconds': o.seconds, 'history': o.result.history} for k, o in outcomes.items()}


def at_bound(o, frac: float = 0.01) -> list:
    """Names whose tuned value lies within ``frac`` of the range from a bound."""
    tol = frac * (o.bounds.ub - o.bounds.lb)
    near = (o.x - o.bounds.lb <= tol) | (o.bounds.ub - o.x <= tol)
    return [n for n, hit in zip(o.bounds.names, near) if hit]


def setup(base, config_path, args) -> dict:
    """What the run did and the config values the report's 'differences' section quotes."""
    p, sc = base.perturbation, base.scenario
    q = args.quick
    return {
        'config': str(config_path), 'quick': bool(q),
        'limits': {'set': getattr(args, 'limits', 'none'),
                   'values': LIMIT_SETS[getattr(args, 'limits', 'none')]},
        'seeds': list(range(args.seed, args.seed + args.seeds)),
        'tuning': {'cost': 'own', 'perturbation': False,
                   'duration': QUICK['duration'] if q else sc.duration,
                   'bounds': {k: tuning.parse_bounds(None, *k.split('+')).as_dict() for k in KEYS},
                   'pso': pso_setup(q)},
        'evaluation': {'duration': sc.duration, 'perturbation_window': [p.t_start, p.t_end],
                       'transient_window': [0.0, TRANSIENT], 'eps_c': base.metrics.eps_c},
        'model': {'dt_control': sc.dt_control, 'dt_plant': sc.dt_plant,
                  'T_h': base.strategy.horizon,
                  'prediction': base.strategy.prediction, 'k_v': base.dynamics.k_v,
                  'k_w': base.dynamics.k_w, 'singularity_floor': base.fosmc.singularity_floor,
                  'lambda': [base.fosmc.lambda1, base.fosmc.lambda2, base.fosmc.lambda3],
                  'lambda2_schedule': base.fosmc.lambda2_schedule, 'eps_x': base.hptc.eps_x,
                  'eps_t': base.hptc.eps_t, 'hptc_phi': base.hptc.phi, 'fosmc_phi': base.fosmc.phi,
                  'ref_pose0': [sc.ref_x0, sc.ref_y0, sc.ref_theta0], 'trajectory': sc.trajectory,
                  'path_file': base.path.file if sc.trajectory == 'path' else None,
                  'anchor': sc.anchor},
    }


def pso_setup(quick: bool) -> dict:
    if quick:
        return {'swarm_size': QUICK['swarm'], 'max_iterations': QUICK['max_iterations']}
    from diffbot_interception.core.pso import PSOOptions
    o = PSOOptions()
    return {'swarm_size': 'min(100, 10 nvars)', 'max_iterations': '200 nvars',
            'max_stall_iterations': o.max_stall_iterations,
            'function_tolerance': o.function_tolerance, 'inertia_range': list(o.inertia_range),
            'y1': o.self_adjustment, 'y2': o.social_adjustment,
            'inertia_update': o.inertia_update}


def one_seed(base, seed, args, config_path) -> tuple:
    t0 = time.perf_counter()
    outcomes = tune_seed(base, seed, args.quick)
    t1 = time.perf_counter()
    records, entries, series = evaluate_seed(base, outcomes, config_path, seed)
    result = {'seed': seed, 'stages': stage_summary(outcomes), 'evaluation': records,
              'claims': {src: claims({k: records[k][src] for k in KEYS})
                         for src in ('tuned', 'paper_gains')},
              'seconds': {'tuning': t1 - t0, 'evaluation': time.perf_counter() - t1}}
    return result, entries, series


def figures(out: Path, series: dict, base) -> dict:
    from diffbot_interception.plots import write_figures
    p = base.perturbation
    title = f'{base.scenario.trajectory}, perturbed in [{p.t_start:g}, {p.t_end:g}] s'
    figs = {}
    for source, sub in (('tuned', 'figures'), ('paper_gains', 'figures_config_gains')):
        paths = write_figures(series[source], out / sub, (p.t_start, p.t_end),
                              f'{title}, {"our tuned" if source == "tuned" else "config"} gains',
                              eps_c=base.metrics.eps_c)
        figs[source] = [str(path.relative_to(out)) for path in paths]
    return figs


def claim_counts(per_seed: list) -> dict:
    ids = [c['id'] for c in per_seed[0]['claims']['tuned']]
    return {i: sum(next(c for c in s['claims']['tuned'] if c['id'] == i)['holds'] for s in per_seed)
            for i in ids}


def paper_tables() -> dict:
    return {'label': "the paper's published values (not computed here)",
            'table3': {k: dict(v) for k, v in paper.TABLE3.items()}, 'table4': dict(paper.TABLE4),
            'table5': {f'{s}+{c}': v for (s, c), v in paper.TABLE5.items()}}

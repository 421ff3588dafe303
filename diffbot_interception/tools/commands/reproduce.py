"""``diffbot reproduce``: the paper's two-stage PSO tuning and comparison in one command.

See :mod:`diffbot_interception.tools.reproduction` for what runs; this module parses the
arguments and writes REPRODUCTION.md, reproduction.json, metrics.json and the figures.
"""
from __future__ import annotations

import argparse
import json
import time
from datetime import datetime, timezone
from pathlib import Path

from diffbot_interception.core.combos import KEYS
from diffbot_interception.core.errors import UsageError
from diffbot_interception.core.params import default_config_path, load_config
from diffbot_interception.tools import reproduction as rp
from diffbot_interception.tools.limits import LIMIT_SETS
from diffbot_interception.tools.reproduction import QUICK
from diffbot_interception.tools.reproduction_doc import reproduction_markdown, summary_text
from diffbot_interception.tools.results import format_table, to_json_value, write_metrics
from diffbot_interception.tools.simulation import path_overrides

DESCRIPTION = """\
Reproduce the paper's comparison with one command (section 4, Tables 3-5, Figures 6-9).

Stage 1: FOSMC g1, g2 tuned by PSO for each strategy (reference, line_of_sight,
interception), bounds g1, g2 in [0, 100] (all of Table 3 lies inside).
Stage 2: HPTC gamma1, gamma2 in [0.001, 10], t_p in [0.001, 2] s, g1, g2 in [0, 100]
with theta_d1 = theta_r (Table 4 lies inside).  T_h stays at the config's value.
Cost: J_ITSE (27) with the strategy's own theta_e (what the paper tunes) over the
config's duration, WITHOUT the perturbation; MATLAB's PSO defaults; the config's gains
(the paper's) are the first particle.  Each stage uses --seed, so `diffbot tune --seed N`
with the same bounds repeats any stage exactly.
Evaluation: the four combinations WITH the perturbation (30) in its window, with our
tuned gains and with the config's gains.  Writes REPRODUCTION.md (tables beside the
paper's values, the paper's claims checked on our numbers, figures), reproduction.json
and metrics.json into --out."""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Create the ``reproduce`` subcommand's parser and set its ``func``."""
    p = subparsers.add_parser('reproduce', help="the paper's two-stage tuning and comparison; "
                              'REPRODUCTION.md', description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--config', type=Path, default=None, metavar='FILE',
                   help='scenario params YAML (default: config/paper_circle.yaml, the paper\'s)')
    p.add_argument('--path', default=None, metavar='FILE',
                   help='the comparison on the waypoints of FILE (CSV or YAML) instead of the '
                   "config's trajectory: sets scenario.trajectory=path and path.file=FILE")
    p.add_argument('--seed', type=int, default=0, help='first PSO seed (default: %(default)s)')
    p.add_argument('--seeds', type=int, default=1, metavar='K',
                   help='tune with seeds seed .. seed+K-1 and report mean and spread; tables, '
                   'claims and figures show the first seed (default: %(default)s)')
    p.add_argument('--out', type=Path, default=None, metavar='DIR',
                   help='output directory (default: runs/<UTC YYYYmmddTHHMMSSZ>_reproduce/)')
    p.add_argument('--quick', action='store_true',
                   help=f'smoke-test budget: tune over {QUICK["duration"]:g} s with '
                   f'{QUICK["swarm"]} particles for {QUICK["max_iterations"]} iterations '
                   '(evaluation unchanged); numbers are then NOT a reproduction')
    p.add_argument('--limits', choices=tuple(LIMIT_SETS), default='none',
                   help='actuator and command limits for tuning and evaluation: none (the '
                   "paper's ideal plant) or realistic (a robot of Table 1's size: traction-"
                   'limited torque, wheel-speed, speed and acceleration limits; see '
                   'tools/limits.py and the README) (default: %(default)s)')
    p.add_argument('--no-figures', dest='figures', action='store_false',
                   help='skip the PNG figures')
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Entry of ``diffbot reproduce``; returns the exit code."""
    if args.seeds < 1:
        raise UsageError(f'--seeds must be at least 1, got {args.seeds}')
    config_path = args.config or default_config_path()
    base = load_config(config_path, {**LIMIT_SETS[args.limits], **path_overrides(args.path)})
    stamp = datetime.now(timezone.utc)
    out = Path(args.out) if args.out else Path('runs') / f'{stamp:%Y%m%dT%H%M%SZ}_reproduce'
    t0 = time.perf_counter()
    per_seed, entries, series = [], None, None
    for seed in range(args.seed, args.seed + args.seeds):
        result, seed_entries, seed_series = rp.one_seed(base, seed, args, config_path)
        per_seed.append(result)
        if entries is None:
            entries, series = seed_entries, seed_series
    t_fig = time.perf_counter()
    figures = rp.figures(out, series, base) if args.figures else {}
    wall = time.perf_counter() - t0
    sims = sum(st['simulations'] for s in per_seed for st in s['stages'].values())
    tune_s = sum(s['seconds']['tuning'] for s in per_seed)
    doc = {'tool': 'reproduce', 'created': stamp.isoformat(timespec='seconds'),
           'setup': rp.setup(base, config_path, args), 'paper': rp.paper_tables(),
           'primary_seed': args.seed, 'per_seed': per_seed, 'claims_held': rp.claim_counts(per_seed),
           'spread': rp.spread(per_seed) if args.seeds > 1 else None, 'figures': figures,
           'timing': {'wall_seconds': wall, 'tuning_seconds': tune_s,
                      'figure_seconds': time.perf_counter() - t_fig if figures else 0.0,
                      'tuning_simulations': sims, 'tuning_sims_per_second': sims / tune_s,
                      # per combination and gain set: one calm and one perturbed run
                      'evaluation_simulations': 2 * 2 * len(KEYS) * args.seeds}}
    out.mkdir(parents=True, exist_ok=True)
    (out / 'reproduction.json').write_text(json.dumps(to_json_value(doc), indent=1) + '\n')
    write_metrics(out / 'metrics.json', entries, tool='reproduce', source='reproduce',
                  created=doc['created'], config=str(config_path), seed=args.seed,
                  perturbation_window=doc['setup']['evaluation']['perturbation_window'],
                  eps_c=base.metrics.eps_c)
    (out / 'REPRODUCTION.md').write_text(reproduction_markdown(doc))
    for src, what in (('tuned', 'our tuned gains'), ('paper_gains', "the config's gains")):
        print(f'\nevaluation runs with the perturbation, {what}:')
        print(format_table([e for e in entries if e['gains_source'] == src], note=src != 'tuned'))
    print('\n' + summary_text(doc))
    print(f'\nwritten: {out / "REPRODUCTION.md"}, reproduction.json, metrics.json'
          + (', figures/, figures_config_gains/' if figures else ''))
    return 0

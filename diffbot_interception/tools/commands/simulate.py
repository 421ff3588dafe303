"""``diffbot simulate``: the offline closed loop of the paper's scenario, metrics and figures.

Runs the chosen strategy/controller combination, or by default the paper's four
(Tables 3-5): reference+fosmc, line_of_sight+fosmc, interception+fosmc, reference+hptc.
Prints the metrics table, writes ``<out>/metrics.json`` (format in
:mod:`diffbot_interception.tools.results`) and the figures into ``<out>/figures/``.
"""
from __future__ import annotations

import argparse
import time
from datetime import datetime, timezone
from pathlib import Path

from diffbot_interception.core.spec import CONTROLLERS, STRATEGIES
from diffbot_interception.tools.simulation import combinations, path_overrides, simulate_combo

DESCRIPTION = """\
Simulate the closed loop of the paper's Figure 2 offline (compiled batch simulator),
print the metrics table, and write metrics.json and PNG figures like the paper's
Figures 6-9 (XY path, posture error and its zoom, velocity commands, wheel torques).

Without --strategy/--controller the paper's four combinations run:
  reference+fosmc, line_of_sight+fosmc, interception+fosmc, reference+hptc.
With one or both, a single combination runs; a missing one is taken from the config
(strategy.name / controller.name; config/paper_circle.yaml: interception, fosmc)."""

EPILOG = """\
examples:
  diffbot simulate --config config/paper_circle.yaml
  diffbot simulate --strategy interception --no-perturb --out /tmp/sim
  diffbot simulate --strategy interception --no-perturb --path waypoints.csv --set scenario.v_d=1.0
  diffbot simulate --config my.yaml --controller kanayama --duration 5 --out /tmp/kan"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Create the ``simulate`` subcommand's parser and set its ``func``."""
    p = subparsers.add_parser('simulate', description=DESCRIPTION, epilog=EPILOG,
                              help='offline simulation: metrics table, metrics.json, figures',
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--config', default=None, metavar='FILE',
                   help='ROS params YAML file (/**: ros__parameters:) (default: the paper '
                   'scenario, config/paper_circle.yaml)')
    p.add_argument('--path', default=None, metavar='FILE',
                   help='follow the waypoints of FILE (CSV x,y[,yaw] with a header, or YAML): '
                   'sets scenario.trajectory=path and path.file=FILE')
    p.add_argument('--set', nargs='+', default=[], metavar='KEY=VALUE',
                   help='override parameters (names as in the README table), e.g. '
                   '--set scenario.v_d=1.0 perturbation.enabled=false')
    p.add_argument('--strategy', choices=STRATEGIES, default=None,
                   help='desired-orientation strategy (choices: %(choices)s; default: the paper '
                   'combinations, or the config\'s strategy.name if --controller is given)')
    p.add_argument('--controller', choices=CONTROLLERS, default=None,
                   help='control law (choices: %(choices)s; default: the paper combinations, '
                   'or the config\'s controller.name if --strategy is given)')
    p.add_argument('--perturb', action=argparse.BooleanOptionalAction, default=None,
                   help='inject the perturbation (30) in its window (default: as the config\'s '
                   'perturbation.enabled)')
    p.add_argument('--duration', type=float, default=None, metavar='T',
                   help='simulated time and ITSE horizon [s] '
                   '(default: the config\'s scenario.duration)')
    p.add_argument('--out', type=Path, default=None, metavar='DIR',
                   help='output directory (default: runs/<UTC YYYYmmddTHHMMSSZ>_simulate/)')
    p.add_argument('--no-figures', dest='figures', action='store_false',
                   help='skip the PNG figures (default: write them into <out>/figures/)')
    p.set_defaults(func=run)
    return p


def _needs_compile() -> bool:
    """True when numba's on-disk cache of the batch simulator looks absent."""
    from diffbot_interception.core import rollout
    try:  # every variant of the loop shares one index file (core.rollout)
        return not Path(rollout.rollout_kernel(rollout.GENERIC)._cache._cache_file._index_path).exists()
    except AttributeError:  # numba internals changed, or no numba: just do not say
        return False


def _overrides(args) -> dict:
    """--set, then --path, then the explicit flags (the last one wins), as bringup does."""
    from diffbot_interception.core.params import parse_overrides
    out = parse_overrides(args.set)
    out.update(path_overrides(args.path))
    if args.duration is not None:
        out['scenario.duration'] = args.duration
    if args.perturb is not None:
        out['perturbation.enabled'] = args.perturb
    return out


def _simulate_all(cfg, combos, config_path):
    entries, series = [], []
    announced = _needs_compile()
    if announced:
        print('compiling simulator (first run only, ~5-20 s)...', flush=True)
    for k, (strategy, controller) in enumerate(combos):
        print(f'simulating {strategy} + {controller} '
              f'({cfg.scenario.duration:g} s, dt {cfg.scenario.dt_control:g} s)...', flush=True)
        start = time.perf_counter()
        entry, run = simulate_combo(cfg, strategy, controller, config_path)
        if entry['diverged']:
            print(f'  warning: {strategy} + {controller} diverged at t = {run.t[-1]:.3f} s',
                  flush=True)
        elapsed = time.perf_counter() - start
        if k == 0 and (announced or elapsed > 3.0):
            print(f'  ({elapsed:.1f} s including compilation, cached on disk for next time)',
                  flush=True)
        entries.append(entry)
        series.append(run)
    return entries, series


def run(args) -> int:
    """Entry of ``diffbot simulate``; returns the exit code."""
    from diffbot_interception.core.params import default_config_path, load_config
    from diffbot_interception.core.reference import build_reference, offline_anchor
    from diffbot_interception.tools.results import format_table, write_metrics
    args.config = args.config or default_config_path()
    cfg = load_config(args.config, _overrides(args))
    for warning in build_reference(cfg, anchor_pose=offline_anchor(cfg)).warnings:
        print(f'warning: path: {warning}', flush=True)
    combos = combinations(cfg, args.strategy, args.controller)
    stamp = datetime.now(timezone.utc)
    out = args.out if args.out is not None else Path('runs') / f'{stamp:%Y%m%dT%H%M%SZ}_simulate'
    entries, series = _simulate_all(cfg, combos, args.config)
    print()
    print(format_table(entries))
    p = cfg.perturbation
    window = (p.t_start, p.t_end) if p.enabled else None
    figures = []
    if args.figures:
        from diffbot_interception.plots import write_figures
        print('writing figures...', flush=True)
        title = (f'{cfg.scenario.trajectory}, {"perturbed" if p.enabled else "unperturbed"}, '
                 f'T = {cfg.scenario.duration:g} s')
        figures = write_figures(series, Path(out) / 'figures', window, title,
                                eps_c=cfg.metrics.eps_c)
    path = write_metrics(Path(out) / 'metrics.json', entries, tool='simulate',
                         created=stamp.isoformat(timespec='seconds'), config=str(args.config),
                         duration=cfg.scenario.duration, perturbation_window=window,
                         eps_c=cfg.metrics.eps_c,
                         figures=[str(f.relative_to(out)) for f in figures])
    print(f'\nmetrics: {path}')
    if figures:
        print(f'figures: {Path(out) / "figures"}/ ({", ".join(f.name for f in figures)})')
    return 0

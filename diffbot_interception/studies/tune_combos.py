"""Tune every combination of a study with the same PSO budget on the same cost (issue 24).

    python -m diffbot_interception.studies.tune_combos config/studies/controllers.yaml

reads the spec's ``base`` and ``combos`` (not their ``config:`` files: it writes them) and,
for each combination, minimises J_path (core.path_cost: the cross-track error and the lag
behind the reference's pace along its path, not the distance to the clock's point) with
the PSO of core.pso: the same swarm, iterations, stall limit and seed for every
combination, over the controller's default bounds (core.tunables.default_bounds; a
follower's speed held to [path length / duration, limits.v_max] by core.tunables.robot_bounds)
and, with the interception strategy, its horizon T_h too.  The training scenario is the spec's base
with ``path.file`` = ``--train-path`` (default: the figure-eight) and the base's noise
seed (``sensing.seed``), without the study's draws: the study then measures the tuned
gains on paths and plants they were not tuned on.  Each tuned config (the base with the
gains) is written where the combo's ``config:`` names it (relative to the spec), with
J_path and J_ITSE (27) of the tuned and the start values beside, and ``tuning.json`` (per
combination: values, costs, simulations, wall time) next to them.  Progress goes to
stderr; each combination's wall time and the total are printed.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import yaml

from diffbot_interception.core.errors import UsageError
from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import batch_vectors, simulate_vectors
from diffbot_interception.core.spec import FOLLOWERS
from diffbot_interception.core.timebase import Timing
from diffbot_interception.core.tunables import default_bounds, robot_bounds
from diffbot_interception.tools import tuning

#: the interception strategy's horizon T_h [s] is tuned with its controller's gains
HORIZON_BOUNDS = 'T_h=0.1:3'
DEFAULT_TRAIN = '../paths/figure_eight.csv'


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='python -m diffbot_interception.studies.tune_combos',
        description=__doc__.split('\n\n', 2)[2], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('spec', type=Path, help='study spec YAML (its base and combos; each combo '
                   'with a config: file name, where its tuned params go)')
    p.add_argument('--train-path', default=DEFAULT_TRAIN, metavar='FILE',
                   help='waypoints of the training scenario, relative to the spec (default: %(default)s)')
    p.add_argument('--swarm', type=int, default=12, help='particles, every combo (default: %(default)s)')
    p.add_argument('--max-iterations', type=int, default=15, metavar='N',
                   help='PSO iterations, every combo (default: %(default)s)')
    p.add_argument('--stall-iterations', type=int, default=20, metavar='N',
                   help='stop after N iterations without improvement (default: %(default)s)')
    p.add_argument('--seed', type=int, default=0, help='PSO seed, every combo (default: %(default)s)')
    p.add_argument('--only', nargs='+', default=None, metavar='KEY',
                   help='tune only these combos (keys as in STUDY.md, e.g. interception+fosmc rpp)')
    return p


def _combos(spec: Path) -> tuple[Path, list]:
    """(base config file, [(key, strategy, controller, output file)]) of the spec."""
    doc = yaml.safe_load(spec.read_text())
    root = spec.parent
    out = []
    for i, c in enumerate(doc['combos']):
        ctrl = c['controller']
        strat = 'reference' if ctrl in FOLLOWERS else c['strategy']
        key = ctrl if ctrl in FOLLOWERS else f'{strat}+{ctrl}'
        if 'config' not in c:
            raise UsageError(f'spec key \'combos[{i}]\' ({key}) needs a config: file to write its tuned params to')
        out.append((key, strat, ctrl, root / c['config']))
    return root / doc['base'], out


def _bounds(strategy: str, controller: str, v_max: float, v_finish: float) -> tuning.Bounds:
    """The controller's default bounds, speeds held to the robot (core.tunables.robot_bounds)."""
    own = robot_bounds(default_bounds(controller), v_max, v_finish)
    items = [f'{n}={lo:.6g}:{hi:.6g}' for n, (lo, hi) in own.items()]
    if strategy == 'interception':
        items.append(HORIZON_BOUNDS)
    return tuning.parse_bounds(items, strategy, controller)


def costs(cfg) -> dict:
    """J_path [m^2 s^2] and J_ITSE (27) own / pose of one run of ``cfg`` (the loop's sums)."""
    res = simulate_vectors(batch_vectors(cfg), Timing.of(cfg.scenario), record=False,
                           measures='cost', path=True)
    return {'J_path': float(res.J_path[0]), 'J_itse_own': float(res.J_own[0]),
            'J_itse_pose': float(res.J_pose[0]), 'diverged': bool(res.diverged[0])}


def finish_speed(cfg) -> float:
    """[m/s] the average speed that drives the reference's path (its arc length) in the
    scenario's duration: the least a follower's speed bound may be."""
    res = simulate_vectors(batch_vectors(cfg), Timing.of(cfg.scenario), record=False,
                           measures='cost', path=True)
    return float(res.path_s[-1]) / cfg.scenario.duration


def tune_one(base_cfg, key, strategy, controller, options, seed, v_finish) -> dict:
    """Tune one combination on J_path; its entry of tuning.json and the tuned config."""
    cfg = base_cfg.replace(**{'strategy.name': strategy, 'controller.name': controller})
    bounds = _bounds(strategy, controller, cfg.limits.v_max, v_finish)
    t0 = time.perf_counter()
    outcome = tuning.run_tune(cfg, bounds, variant='path', seed=seed, options=options,
                              progress_label=key)
    wall = time.perf_counter() - t0
    start = costs(tuning.apply_values(cfg, bounds.names, outcome.start))
    tuned = costs(outcome.cfg)
    return {'key': key, 'strategy': strategy, 'controller': controller, 'bounds': bounds.as_dict(),
            'values': outcome.values, 'start': start, 'tuned': tuned,
            'iterations': int(outcome.result.iterations), 'simulations': int(outcome.result.evaluations),
            'seconds': wall, 'message': outcome.result.message}, outcome.cfg


def _header(entry, args, train) -> list:
    t, s = entry['tuned'], entry['start']
    return [f"{entry['key']} tuned by python -m diffbot_interception.studies.tune_combos {args.spec}",
            f'PSO: swarm {args.swarm}, at most {args.max_iterations} iterations, stall {args.stall_iterations}, '
            f"seed {args.seed}; {entry['simulations']} simulations in {entry['seconds']:.1f} s",
            f'cost J_path on {train} (the base\'s conditions and noise seed); bounds '
            + ' '.join(f'{n}={lo:g}:{hi:g}' for n, (lo, hi) in entry['bounds'].items()),
            f"J_path {s['J_path']:.4g} -> {t['J_path']:.4g} m^2 s^2; J_ITSE own {s['J_itse_own']:.4g} -> "
            f"{t['J_itse_own']:.4g}, pose {s['J_itse_pose']:.4g} -> {t['J_itse_pose']:.4g}"]


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        base, combos = _combos(args.spec)
        train = (args.spec.parent / args.train_path).resolve()
        if not train.exists():
            raise UsageError(f'--train-path: no file {train}')
        base_cfg = load_config(base, {'path.file': str(train)})
        options = tuning.pso_options(1, args.swarm, args.max_iterations, args.stall_iterations)
    except (UsageError, OSError, KeyError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    entries, t_all = [], time.perf_counter()
    v_finish = finish_speed(base_cfg)
    for key, strategy, controller, out in combos:
        if args.only and key not in args.only:
            continue
        entry, cfg = tune_one(base_cfg, key, strategy, controller, options, args.seed, v_finish)
        out.parent.mkdir(parents=True, exist_ok=True)
        rel = os.path.relpath(train, out.parent.resolve())  # found beside the file (load_config)
        tuning.write_params(cfg.replace(**{'path.file': rel}), out, _header(entry, args, train.name))
        entry['file'] = out.name
        entries.append(entry)
        t = entry['tuned']
        print(f"{key:<22} J_path {t['J_path']:10.4g}  J_itse_own {t['J_itse_own']:10.4g}  "
              f"{entry['simulations']:4d} sims  {entry['seconds']:7.1f} s  -> {out}", flush=True)
    total = time.perf_counter() - t_all
    if entries:
        folder = combos[0][3].parent
        summary = {'spec': str(args.spec), 'train_path': train.name, 'swarm': args.swarm,
                   'max_iterations': args.max_iterations, 'stall_iterations': args.stall_iterations,
                   'seed': args.seed, 'cost': 'J_path', 'seconds': total, 'load_average': _load(),
                   'combos': entries}
        (folder / 'tuning.json').write_text(json.dumps(summary, indent=1, default=float) + '\n')
    print(f'tuned {len(entries)} combos in {total:.1f} s (load average {_load()})', flush=True)
    return 0


def _load() -> list:
    return [round(x, 2) for x in os.getloadavg()]


if __name__ == '__main__':
    sys.exit(main())

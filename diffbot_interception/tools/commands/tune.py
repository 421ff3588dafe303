"""``diffbot tune``: PSO gain tuning of one strategy/controller combination (eq. 27-28).

Minimises J_ITSE over box bounds with the MATLAB-style particle swarm, shows a
progress line on stderr, prints the best values with J (own and pose) and T_c of one
simulation of them, and writes a params YAML that ``bringup --config`` runs as it is.
"""
from __future__ import annotations

import argparse
import math
import shlex
import sys
from pathlib import Path

from diffbot_interception.core.spec import CONTROLLERS, FOLLOWERS, STRATEGIES
from diffbot_interception.tools import tuning
from diffbot_interception.tools.simulation import path_overrides

DESCRIPTION = """\
Tune the gains of one strategy/controller combination by particle swarm optimisation
(paper section 3.5: MATLAB's particleswarm, eq. 28; cost J_ITSE, eq. 27, or J_path),
simulating the whole swarm per iteration with the compiled batch simulator.
A path follower (rpp, graceful, mppi: Nav2's) is tuned on J_path by default: the
cross-track error to the reference's path and the arc length it has fallen behind at the
end, not the clock it never sees; the strategy does not apply to it. Before the swarm
starts, one simulation is timed and the budget's worst case printed: MPPI samples
batch_size x time_steps rollouts per control step, so its tune costs hours at MATLAB's
default budget (set scenario.dt_control to its rate, e.g. 0.02, and bound the budget).

The tuning scenario is the config's (duration, robot, trajectory). By default it runs
WITHOUT the perturbation (30): the paper's Tables 3-4 are the "optimal gains" tuned on
the unperturbed scenario, and the perturbation is applied only when evaluating them.
--perturb tunes with it.

The config's current values of the tuned parameters (config/paper_circle.yaml: the
paper's gains) are the first particle of the initial swarm, clipped into the bounds.
Output: a params YAML holding the full input config with the tuned values at their
keys (g1, g2 -> fosmc.gains.<strategy>, or hptc.gains for hptc; T_h ->
strategy.horizon; gamma1, gamma2, t_p -> hptc.*; phi -> fosmc.phi or hptc.phi;
lambda1-3 -> fosmc.*; k_x, k_y, k_theta -> kanayama.*; a path follower's parameters ->
rpp.*, graceful.*, mppi.*, Nav2's names) and strategy.name and
controller.name set; everything else, perturbation.enabled included, as in the input,
so that `bringup --config FILE` runs the tuned combination on the input's scenario."""

def _epilog_bounds() -> str:
    """The registry's default bounds and names, as the epilog shows them."""
    from diffbot_interception.core import tunables
    lines = ['default bounds (without --bounds):']
    for c in CONTROLLERS:
        items = ' '.join(f'{n}={lo:g}:{hi:g}' for n, (lo, hi) in tunables.default_bounds(c).items())
        lines.append(f'  {c + ":":<9} {items}')
    lines.append('tunable names: ' + ' '.join(tunables.NAMES) + ' (each where it acts)')
    return '\n'.join(lines) + '\n'


EPILOG = _epilog_bounds() + """\
examples:
  diffbot tune --config config/paper_circle.yaml --strategy interception --controller fosmc \\
      --bounds g1=0:100 g2=0:100 T_h=0.05:1
  diffbot tune --config config/paper_circle.yaml --strategy reference --controller hptc --seed 3
  bringup --config tuned_interception_fosmc.yaml"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Create the ``tune`` subcommand's parser and set its ``func``."""
    p = subparsers.add_parser('tune', help='PSO gain tuning of one combination; writes a params YAML',
                              description=DESCRIPTION, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--config', required=True, metavar='FILE',
                   help='ROS params YAML file (/**: ros__parameters:), e.g. config/paper_circle.yaml')
    p.add_argument('--path', default=None, metavar='FILE',
                   help='tune on the waypoints of FILE (CSV or YAML): sets scenario.trajectory=path '
                   'and path.file=FILE (the written params keep them)')
    p.add_argument('--strategy', choices=STRATEGIES, default=None,
                   help="desired-orientation strategy (choices: %(choices)s; default: the config's)")
    p.add_argument('--controller', choices=CONTROLLERS, default=None,
                   help="control law (choices: %(choices)s; default: the config's)")
    p.add_argument('--bounds', nargs='+', metavar='NAME=LO:HI', default=None,
                   help='parameters to tune and their bounds, e.g. g1=0:100 g2=0:100 T_h=0.05:1 '
                   '(default: see below)')
    p.add_argument('--cost', choices=('itse', 'own', 'pose', 'path'), default=None,
                   help="cost: 'itse' (= 'own') J_ITSE with the strategy's theta_e (what the paper "
                   "tunes), 'pose' J_ITSE with theta_r - theta, 'path' J_path: cross-track error "
                   'and progress along the reference\'s path, not its clock (core.path_cost) '
                   '(default: itse for fosmc, hptc, kanayama; path for rpp, graceful, mppi)')
    p.add_argument('--perturb', action=argparse.BooleanOptionalAction, default=False,
                   help='tune with the perturbation (30) injected (default: without, as the '
                   "paper's optimal gains)")
    p.add_argument('--seed', type=int, default=0, help='PSO random seed (default: %(default)s)')
    p.add_argument('--swarm', type=int, default=None, metavar='N',
                   help='particles (default: min(100, 10 x number of tuned parameters))')
    p.add_argument('--max-iterations', type=int, default=None, metavar='N',
                   help='iteration limit (default: 200 x number of tuned parameters)')
    p.add_argument('--stall-iterations', type=int, default=None, metavar='N',
                   help='stop after N iterations without relative improvement > 1e-6 (default: 20)')
    p.add_argument('--out', type=Path, default=None, metavar='FILE',
                   help='params YAML to write (default: tuned_<strategy>_<controller>.yaml)')
    p.set_defaults(func=run)
    return p


def _row(label, names, values, entry) -> str:
    cells = ''.join(f'{values[n]:>{max(11, len(n) + 2)}.5g}' for n in names)
    tc = entry['T_c']
    tc_text = '-' if tc is None or not math.isfinite(tc) else f'{tc:.3f}'
    return (f'{label:<8}{cells}{entry["J_itse_own"]:>11.5g}{entry["J_itse_pose"]:>11.5g}'
            f'{entry["path"]["J_path"]:>11.5g}{tc_text:>9}')


def _setting(cfg) -> str:
    """One line on what the swarm simulates: the plant, the control rate and the limits."""
    pl, lim, dt = cfg.plant, cfg.limits, cfg.scenario.dt_control
    gains = f', gains k_v {pl.k_v:.3g}, k_w {pl.k_w:.3g}' if (pl.k_v, pl.k_w) != (1.0, 1.0) else ''
    if pl.model == 'skid_lag':  # core.skid_lag: the coupling and the slip
        gains += (f', k_w {pl.k_w + pl.k_slip:.3g} in a turn (slip, tau {pl.tau_slip:.2g} s), '
                  f'coupling k_vw {pl.k_vw:.3g} m/rad, k_wv {pl.k_wv:.3g} rad/m')
    plant = (f'{pl.model} (tau_v {pl.tau_v * 1e3:.1f} ms, tau_w {pl.tau_w * 1e3:.1f} ms, '
             f'delay {pl.delay * 1e3:.1f} ms{gains})' if pl.model != 'torque' else pl.model)

    bounds = [f'{name} {value:.3g} {unit}' for name, value, unit in (
        ('v', lim.v_max, 'm/s'), ('omega', lim.w_max, 'rad/s'), ('a', lim.a_max, 'm/s^2'),
        ('alpha', lim.alpha_max, 'rad/s^2')) if math.isfinite(value)]
    ki = cfg.controller.ki_v, cfg.controller.ki_w
    term = f'; steady-error term ki_v {ki[0]:.3g}, ki_w {ki[1]:.3g} 1/s^2' if any(ki) else ''
    return (f'plant {plant}, control at {1.0 / dt:.4g} Hz (dt_control {dt:g} s), limits '
            + (', '.join(bounds) if bounds else 'none') + term)


def _report(outcome, cfg, config_path) -> tuple[str, dict]:
    """The printed comparison of start and tuned values, and the tuned run's entry."""
    from diffbot_interception.tools.simulation import simulate_combo
    s, c = cfg.strategy.name, cfg.controller.name
    names = outcome.bounds.names
    tuned, _ = simulate_combo(outcome.cfg, s, c, config_path)
    start, _ = simulate_combo(tuning.apply_values(cfg, names, outcome.start), s, c, config_path)
    res = outcome.result
    lines = [f'tuned {s} + {c}: cost {tuning.COST_LABELS[outcome.variant]}, '
             f'{"with" if cfg.perturbation.enabled else "without"} perturbation, '
             f'T = {cfg.scenario.duration:g} s, bounds {outcome.bounds.text()}',
             _setting(cfg),
             f'PSO: {res.iterations} iterations, {res.evaluations} simulations in '
             f'{outcome.seconds:.1f} s ({outcome.sims_per_second:.0f} sims/s); {res.message}',
             '',
             f'{"":<8}' + ''.join(f'{n:>{max(11, len(n) + 2)}}' for n in names)
             + f'{"J_own":>11}{"J_pose":>11}{"J_path":>11}{"T_c [s]":>9}',
             _row('start', names, dict(zip(names, outcome.start)), start),
             _row('tuned', names, outcome.values, tuned),
             "start: the config's values (clipped into the bounds), the first particle; "
             'T_c: max(|x_e|, |y_e|, |theta_e|) < eps_c from then on',
             *tuning.bound_notes(outcome.bounds, outcome.x, s, c)]
    return '\n'.join(lines), tuned


def _run_hint(path, cfg, remaps='') -> str:
    """How to run the written file: on the robot too when it is a realtime config, with the
    driver's ``--remap`` flags the input's header names (:mod:`..driver_topics`)."""
    sim = f'simulated: bringup --config {path}'
    if cfg.ros.mode != 'realtime':
        return f'run it: bringup --config {path}'
    return f'on the robot: bringup --no-plant --config {path}{remaps}; {sim}'


def run(args) -> int:
    """Entry of ``diffbot tune``; returns the exit code."""
    from diffbot_interception.core.params import load_config
    from diffbot_interception.identification.driver_topics import read_remaps, remap_comment_of
    base = load_config(args.config, path_overrides(args.path))
    controller = args.controller or base.controller.name
    strategy = 'reference' if controller in FOLLOWERS else args.strategy or base.strategy.name
    bounds = tuning.parse_bounds(args.bounds, strategy, controller)
    options = tuning.pso_options(len(bounds.names), args.swarm, args.max_iterations,
                                 args.stall_iterations)
    cfg = tuning.combo_config(base, strategy, controller, perturb=args.perturb)
    out = args.out or Path(f'tuned_{strategy}_{controller}.yaml')
    variant = tuning.cost_variant(args.cost, controller)
    print(tuning.budget_text(cfg, bounds, options, variant), flush=True)
    outcome = tuning.run_tune(cfg, bounds, variant=variant, seed=args.seed, options=options,
                              progress_label=f'tune {strategy}+{controller}')
    text, entry = _report(outcome, cfg, args.config)
    remaps = read_remaps(args.config)
    print(text)
    final = tuning.apply_values(tuning.combo_config(base, strategy, controller),
                                bounds.names, outcome.x)
    command = 'diffbot ' + ' '.join(shlex.quote(a) for a in sys.argv[1:]) \
        if sys.argv[1:2] == ['tune'] else 'diffbot tune'
    header = [f'Tuned by `{command}` (seed {args.seed}).',
              f'{outcome.result.iterations} PSO iterations, {outcome.result.evaluations} '
              f'simulations, stop: {outcome.result.stop_reason}. Tuned on '
              f'{"the perturbed" if args.perturb else "the unperturbed"} scenario: '
              f'J_own = {entry["J_itse_own"]:.6g}, J_pose = {entry["J_itse_pose"]:.6g}, '
              f'J_path = {entry["path"]["J_path"]:.6g} (tuned on {tuning.COST_LABELS[variant]}).',
              'Tuned values: ' + ', '.join(f'{n} = {v:.6g}' for n, v in outcome.values.items()),
              'The rest is the input config (plant, sensing, limits, scenario); '
              + _run_hint('<this file>', final, remaps)]
    if remaps:
        header.append(remap_comment_of(remaps))
    path = tuning.write_params(final, out, header)
    print(f'\nwritten: {path}  ({_run_hint(path, final, remaps)})')
    return 0

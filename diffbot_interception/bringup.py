"""bringup: start the node graph of Figure 2 as processes, supervise it, report the run.

ROS launch is not available from the package registries, so this script does its
job: one process per node, all reading the run's params file, in a ROS domain of
their own with localhost-only discovery unless told otherwise.  A node that exits
early stops the run (exit 1, naming it and its last log lines); Ctrl-C or SIGTERM
stops everything cleanly; at the end of the scenario the metrics table is printed.
"""
from __future__ import annotations

import argparse
import math
import os
import random
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from .core.params import ConfigError, default_config_path, dump_config, load_config
from .composition import composed_process
from .core.spec import CONTROLLERS, STRATEGIES
from .supervisor import NodeProcess, Supervisor

NODES = ('reference', 'error_transform', 'controller', 'plant')
EPILOG = '''examples:
  bringup                                   the paper scenario, lockstep, recorded
  bringup --strategy reference --controller hptc --duration 5
  bringup --mode realtime --set scenario.dt_control=0.005
  bringup --no-plant --domain-id 7          with a real robot driver on cmd_vel/odom

exit codes: 0 done, 1 a node failed or the report failed, 2 bad parameters, 130 stopped'''


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='bringup', description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG)
    p.add_argument('--config', type=Path, default=None,
                   help='ROS params YAML (default: the paper scenario config/paper_circle.yaml)')
    p.add_argument('--mode', choices=('lockstep', 'realtime'), help='run mode (default: from config)')
    p.add_argument('--strategy', choices=STRATEGIES, help='desired-orientation strategy')
    p.add_argument('--controller', choices=CONTROLLERS, help='kinematic controller')
    p.add_argument('--duration', type=float, help='scenario duration [s]')
    p.add_argument('--no-plant', action='store_true',
                   help='start everything but the plant: a real robot driver serves cmd_vel/odom')
    p.add_argument('--no-record', action='store_true', help='do not start the recorder')
    p.add_argument('--no-figures', action='store_true', help='write metrics.json, draw no figures')
    how = p.add_mutually_exclusive_group()
    how.add_argument('--composed', dest='composed', action='store_true', default=True,
                     help='every node and the recorder in one process on one executor '
                          '(default: the fastest; see README)')
    how.add_argument('--processes', dest='composed', action='store_false',
                     help='one process per node (isolation: a node that crashes hard takes '
                          'only itself down)')
    p.add_argument('--out', type=Path, help='run directory (default: runs/<UTC time>_<scenario>/)')
    p.add_argument('--domain-id', type=int,
                   help='ROS_DOMAIN_ID (default: a random one of 1-100, printed)')
    p.add_argument('--discovery-range', default='LOCALHOST', choices=('LOCALHOST', 'SUBNET'),
                   help='ROS_AUTOMATIC_DISCOVERY_RANGE (default: LOCALHOST); SUBNET lets other '
                        'machines in (see README)')
    p.add_argument('--set', nargs='*', default=[], metavar='KEY=VALUE',
                   help='override parameters (names as in the README table), e.g. '
                        '--set scenario.dt_control=0.01 limits.v_max=2.0')
    p.add_argument('--startup-delay', type=float, default=6.0,
                   help='realtime: seconds from start to scenario t = 0, for the nodes to start '
                        'and discover each other (default: 6)')
    return p


def resolve_config(args):
    """The run's Config: file, then --set, then the explicit flags. Raises ConfigError."""
    import yaml
    overrides = {}
    for item in args.set:
        key, sep, value = item.partition('=')
        if not sep:
            raise ConfigError(f'--set expects KEY=VALUE, got {item!r}')
        overrides[key] = yaml.safe_load(value)
    for flag, key in (('mode', 'ros.mode'), ('strategy', 'strategy.name'),
                      ('controller', 'controller.name'), ('duration', 'scenario.duration')):
        if getattr(args, flag) is not None:
            overrides[key] = getattr(args, flag)
    cfg = load_config(args.config or default_config_path(), overrides)
    if args.no_plant and 'ros.mode' not in overrides:
        cfg = cfg.replace(**{'ros.mode': 'realtime'})
    if cfg.ros.mode == 'realtime':
        cfg = cfg.replace(**{'ros.start_time': time.time() + args.startup_delay})
    return cfg


def node_processes(cfg, args, run_dir: Path, params: Path) -> list[NodeProcess]:
    sim_time = cfg.ros.mode == 'lockstep'
    names = [n for n in NODES if not (args.no_plant and n == 'plant')]
    if args.composed:
        return [composed_process(names, None if args.no_record else run_dir / 'bag', sim_time,
                                 params, run_dir)]
    procs = []
    if not args.no_record:
        bag = run_dir / 'bag'
        procs.append(NodeProcess('recorder', 'diffbot_interception.nodes.recorder_node',
                                 ['-p', f'bag_path:={bag}'], params, run_dir, False))
    for name in names:
        procs.append(NodeProcess(name, f'diffbot_interception.nodes.{name}_node', [], params,
                                 run_dir, sim_time and name != 'plant'))
    return procs


def main(argv=None) -> int:
    t_begin = time.monotonic()
    args = build_parser().parse_args(argv)
    try:
        cfg = resolve_config(args)
    except ConfigError as exc:
        print(f'bringup: error: {exc}', file=sys.stderr)
        return 2
    stamp = datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    name = f'{cfg.scenario.trajectory}_{cfg.strategy.name}_{cfg.controller.name}'
    run_dir = args.out or Path('runs') / f'{stamp}_{name}'
    (run_dir / 'logs').mkdir(parents=True, exist_ok=True)
    if args.no_record is False:
        cfg = cfg.replace(**{'ros.wait_for_subscribers': max(cfg.ros.wait_for_subscribers, 1)})
    params = run_dir / 'params.yaml'
    dump_config(cfg, params)
    domain = args.domain_id if args.domain_id is not None else random.randint(1, 100)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE=args.discovery_range,
               PYTHONUNBUFFERED='1', RCUTILS_COLORIZED_OUTPUT='0')
    print(f'bringup: {name}, mode {cfg.ros.mode}, {"composed" if args.composed else "processes"}, '
          f'ROS_DOMAIN_ID={domain}, '
          f'discovery {args.discovery_range}, run directory {run_dir}', flush=True)
    procs = node_processes(cfg, args, run_dir, params)
    end_node = None if args.no_plant else ('composed' if args.composed else 'plant')
    wall_limit = None
    if args.no_plant:
        wall_limit = cfg.ros.start_time - time.time() + cfg.scenario.duration
    elif cfg.ros.mode == 'realtime':
        wall_limit = cfg.ros.start_time - time.time() + cfg.scenario.duration + 30.0
    sup = Supervisor(procs, env, end_node=end_node, wall_limit=wall_limit)
    status = sup.run()
    if status.failed:
        print(f'bringup: {status.message}', file=sys.stderr)
        return 1
    t_graph = time.monotonic()
    code = finish_run(cfg, run_dir, args)
    print(f'bringup: wall {time.monotonic() - t_begin:.1f} s: graph {t_graph - t_begin:.1f} s '
          f'(start, scenario, stop), report {time.monotonic() - t_graph:.1f} s', flush=True)
    if status.interrupted:
        return 130
    return code


def finish_run(cfg, run_dir: Path, args) -> int:
    """Report on the bag: metrics.json, figures, the printed table."""
    if args.no_record:
        print(f'bringup: done (no recording); run directory {run_dir}')
        return 0
    from .tools.report import report_bag
    from .tools.results import format_table
    try:
        runs = report_bag(run_dir / 'bag', cfg, run_dir, source='bringup',
                          figures=not args.no_figures)
    except Exception as exc:  # noqa: BLE001 - the run itself succeeded; say what failed
        print(f'bringup: the report on {run_dir / "bag"} failed: {exc}', file=sys.stderr)
        return 1
    print(format_table(runs))
    for warning in runs[0].get('warnings', []):
        print(f'bringup: warning: {warning}', file=sys.stderr)
    print(f'bringup: run directory {run_dir} (bag/, metrics.json, figures/, logs/)')
    return 0 if all(math.isfinite(r['J_itse_own']) for r in runs) else 1


if __name__ == '__main__':
    sys.exit(main())

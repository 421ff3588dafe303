"""bringup: start the graph of Figure 2 (one process or one per node), supervise it, report the run.

ROS launch is not available from the package registries, so this script does its
job: one process per node, all reading the run's params file, in the user's ROS domain
(a private one for a lockstep simulation when none is set) with localhost-only
discovery unless told otherwise, with the namespace and remaps given (:mod:`.rosenv`).
A node that exits early, or a lockstep step that stops coming, stops the run (exit 1,
naming the node and its last log lines); Ctrl-C, SIGTERM or SIGHUP stops everything
cleanly, and no node outlives bringup; at the end the metrics table is printed.
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from diffbot_interception.contract import ENV as PROGRESS_ENV
from diffbot_interception.contract import NODES, ArgumentError, check_qos_override
from diffbot_interception.core.params import (
    ConfigError,
    default_config_path,
    dump_config,
    load_config,
    parse_overrides,
    read_params,
    ros_settings,
)
from diffbot_interception.core.paths.waypoints import PathError  # not .timed: no numba before the graph starts
from diffbot_interception.core.spec import CONTROLLERS, STRATEGIES
from diffbot_interception.foxglove import inprocess as foxglove_view
from diffbot_interception.launch import excite as excite
from diffbot_interception.launch import report_warm, standing
from diffbot_interception.launch.rosenv import (
    RANGES,
    normalise_namespace,
    parse_remap,
    resolve_environment,
    resolve_topic,
    ros_arguments,
)
from diffbot_interception.launch.stall_watch import StallWatch
from diffbot_interception.launch.supervisor import COMPOSED_NAME, NodeProcess, Supervisor, composed_process
from diffbot_interception.nodes import rt_sched

#: ``args.composed`` of ``--chain``: the nodes composed in one process, the recorder apart
CHAIN = 'chain'
#: --lifecycle: where the managed nodes start (:mod:`..nodes.managed`)
LIFECYCLE = ('active', 'unconfigured')
#: the nodes that are lifecycle nodes in realtime mode
MANAGED = ('reference', 'error_transform', 'controller', 'follow_path')
#: what a run leaves in its directory; a directory holding any of them holds a run
RUN_ENTRIES = ('params.yaml', 'logs', 'bag', 'metrics.json', 'figures')
#: the graph's topics as the nodes name them (recorded under their resolved names)
GRAPH_TOPICS = ('odom', 'reference', 'reference_path', 'reference_plan', 'tracking_error',
                'cmd_vel', 'wheel_states', 'perturbation', 'clock', 'markers', 'diagnostics',
                'parameter_events', 'plan', 'navigation_end')
REPORT_TOPICS = ('odom', 'reference', 'tracking_error', 'cmd_vel', 'wheel_states',
                 'reference_path', 'reference_plan')
LIMITS = ('limits.v_max', 'limits.w_max', 'limits.a_max', 'limits.alpha_max')
EPILOG = '''examples:
  bringup                                   the paper scenario, lockstep, recorded
  bringup --strategy reference --controller hptc --duration 5
  bringup --mode realtime --set scenario.dt_control=0.005
  bringup --no-plant --config config/real_robot.yaml      with a real robot driver (see README)
  bringup --no-plant --remap cmd_vel:=/diffbot_base_controller/cmd_vel \\
          --remap odom:=/diffbot_base_controller/odom     a ros2_control driver's names
  bringup --no-plant --namespace robot2     a second robot in the same ROS domain
  bringup --no-plant --excite --duration 60 record the bag `diffbot identify` fits
  bringup --mode realtime --foxglove        watch it live in Foxglove on ws://127.0.0.1:8765
  bringup --no-plant --standing --set scenario.trajectory=path
                                            a standing controller: plans on `plan` and Nav2's
                                            follow_path action, until Ctrl-C (README "Standing controller")

ROS domain: --domain-id, else ROS_DOMAIN_ID, else (lockstep simulation only) a private one.

exit codes: 0 done, 1 a node failed, stalled or the report failed, 2 bad parameters or
options, 130 stopped'''


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='bringup', description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG)
    p.add_argument('--config', type=Path, default=None,
                   help='ROS params YAML (default: the paper scenario config/paper_circle.yaml)')
    p.add_argument('--mode', choices=('lockstep', 'realtime'),
                   help="run mode (default: the config's, else lockstep; realtime with --no-plant)")
    p.add_argument('--strategy', choices=STRATEGIES, help='desired-orientation strategy')
    p.add_argument('--controller', choices=CONTROLLERS, help='kinematic controller')
    p.add_argument('--duration', type=float, help='scenario duration [s]')
    p.add_argument('--no-plant', action='store_true',
                   help='start everything but the plant: a real robot driver serves cmd_vel/odom')
    p.add_argument('--no-record', action='store_true', help='do not start the recorder')
    p.add_argument('--sim-time', action='store_true',
                   help='realtime: every node runs on an outside simulator\'s /clock (as Gazebo\'s '
                        'use_sim_time; the same as --set use_sim_time=true): the reference, the '
                        'watchdogs and the timeouts follow /clock at any rate; bringup then runs '
                        'until Ctrl-C or a path\'s goal (the duration is sim time)')
    p.add_argument('--no-figures', action='store_true', help='write metrics.json, draw no figures')
    how = p.add_mutually_exclusive_group()
    how.add_argument('--composed', dest='composed', action='store_true', default=None,
                     help='every node and the recorder in one process on one executor (default '
                          'in simulation: the fastest; see README)')
    how.add_argument('--processes', dest='composed', action='store_false',
                     help='one process per node (default with --no-plant: a node that crashes '
                          'hard takes only itself down; a DDS hop between processes per node)')
    how.add_argument('--chain', dest='composed', action='store_const', const=CHAIN,
                     help='the nodes in one process, the recorder in its own (one DDS hop from '
                          'the driver to the answer instead of three; whatever the chain does, '
                          'the recorder finalises the bag; see README)')
    p.add_argument('--out', type=Path, help='run directory (default: runs/<UTC time>_<scenario>/); '
                   'one that holds a run is refused unless --overwrite')
    p.add_argument('--overwrite', action='store_true',
                   help='replace the run held by --out (its ' + ', '.join(RUN_ENTRIES) + ')')
    p.add_argument('--domain-id', type=int,
                   help='ROS_DOMAIN_ID (default: the environment\'s; if unset, a lockstep '
                        'simulation takes a random one of 1-100, printed)')
    p.add_argument('--discovery-range', default=None, choices=RANGES,
                   help='ROS_AUTOMATIC_DISCOVERY_RANGE (default: the environment\'s, else '
                        'LOCALHOST); SUBNET lets other machines in (see README)')
    p.add_argument('--namespace', default=None, metavar='NS',
                   help='run every node in namespace NS (ROS: -r __ns:=/NS)')
    p.add_argument('--remap', action='append', default=[], metavar='FROM:=TO',
                   help='remap a topic for every node (ROS: -r FROM:=TO); repeatable')
    p.add_argument('--set', nargs='*', default=[], metavar='KEY=VALUE',
                   help='override parameters (names as in the README table), e.g. '
                        '--set scenario.dt_control=0.01 limits.v_max=2.0')
    excite.add_arguments(p)
    p.add_argument('--foxglove', nargs='?', type=int, const=8765, default=None, metavar='PORT',
                   help='live view: serve the graph to Foxglove on ws://ADDRESS:PORT (default '
                        'port 8765; off unless given; see foxglove_live --help)')
    p.add_argument('--foxglove-address', default='127.0.0.1', metavar='ADDRESS',
                   help="with --foxglove: the address to listen on (default 127.0.0.1, this "
                        "machine only, as foxglove_bridge's address; 0.0.0.0: every interface)")
    p.add_argument('--standing', action='store_true',
                   help='with --no-plant and a path on path.topic: run until Ctrl-C/SIGTERM, '
                        'following each plan (topic plan, action follow_path) and idling between '
                        'them; one line per navigation, navigations.jsonl in the run directory')
    p.add_argument('--lifecycle', choices=LIFECYCLE, default='active',
                   help='realtime: the lifecycle nodes (reference, error_transform, controller, '
                        'follow_path) configure and activate themselves (active, the default), or '
                        'stay unconfigured until a lifecycle manager moves them (unconfigured: '
                        'Nav2\'s, or diffbot_lifecycle startup; needs --processes); README '
                        '"With Nav2"')
    p.add_argument('--startup-delay', type=float, default=6.0,
                   help='realtime: seconds from start to scenario t = 0, for the nodes to start '
                        'and discover each other (default: 6)')
    return p


@dataclass(frozen=True)
class ConfigSource:
    """The config file and --set items, each read once: ``file`` and ``overrides`` are
    ``{dotted name: value}`` (the file's not yet checked; --set values read as YAML)."""

    path: Path
    file: dict
    overrides: dict

    @classmethod
    def read(cls, args) -> 'ConfigSource':
        """Raises ConfigError (unreadable file, a --set item without '=')."""
        path = Path(args.config or default_config_path())
        return cls(path, read_params(path), parse_overrides(args.set))

    def qos(self) -> dict:
        """The ROS QoS override settings of the file and --set (for the nodes)."""
        return ros_settings({**self.file, **self.overrides})


def resolve_config(args, source: ConfigSource):
    """The run's Config: file, then --set, then the explicit flags. Raises ConfigError.

    Mode: --mode (or --set ros.mode), else realtime with --no-plant, else the file's
    ``ros.mode``, else lockstep (a simulation owns its time).
    """
    overrides = dict(source.overrides)
    args.sim_time = _sim_time(args, overrides, source.file)
    for flag, key in (('mode', 'ros.mode'), ('strategy', 'strategy.name'),
                      ('controller', 'controller.name'), ('duration', 'scenario.duration')):
        if getattr(args, flag) is not None:
            overrides[key] = getattr(args, flag)
    if 'ros.mode' not in overrides:
        overrides['ros.mode'] = 'realtime' if args.no_plant else source.file.get('ros.mode', 'lockstep')
    if overrides['ros.mode'] == 'lockstep' and args.sim_time:
        raise ConfigError('use_sim_time (--sim-time) is for an outside simulator\'s /clock in '
                          'realtime mode (--mode realtime or --no-plant); lockstep runs on the '
                          'plant\'s /clock already')
    if overrides['ros.mode'] == 'realtime' and not args.sim_time:  # sim time: t = /clock's
        overrides['ros.start_time'] = time.time() + args.startup_delay
    file = {k: v for k, v in source.file.items() if k != 'use_sim_time'}
    return load_config(source.path, overrides, file_params=file)


def _sim_time(args, overrides: dict, file: dict) -> bool:
    """--sim-time, or ``use_sim_time`` of --set or the config file (taken out of both:
    rclpy's own parameter, not one of the spec's).  Raises ConfigError for a non-bool."""
    value = overrides.pop('use_sim_time', file.get('use_sim_time', False))
    if not isinstance(value, bool):
        raise ConfigError(f'use_sim_time = {value!r} refused; allowed true | false')
    return bool(getattr(args, 'sim_time', False) or value)


def check_reference(cfg) -> None:
    """A path.file is read and timed before any node starts (PathError: exit 2, one line);
    what was done to it is printed, as where a path from a planner is awaited."""
    from diffbot_interception.core.reference import build_reference, offline_anchor
    if cfg.scenario.trajectory != 'path':
        return
    if not cfg.path.file:
        print(f'bringup: the reference waits for a nav_msgs/Path on {cfg.path.topic!r} '
              f'(frame {cfg.ros.odom_frame!r})', flush=True)
        return
    for warning in build_reference(cfg, anchor_pose=offline_anchor(cfg)).warnings:
        print(f'bringup: warning: path {cfg.path.file}: {warning}', flush=True)


def prepare_run_dir(run_dir: Path, overwrite: bool) -> None:
    """Refuse a directory that holds a run (ArgumentError), or clear it with ``overwrite``."""
    held = [e for e in RUN_ENTRIES if (run_dir / e).exists() and
            (e != 'bag' or (run_dir / e).is_dir())]
    if held and not overwrite:
        raise ArgumentError(f'--out {run_dir} holds a run ({", ".join(held)}); choose another '
                            'directory or pass --overwrite to replace it')
    for entry in held:
        path = run_dir / entry
        shutil.rmtree(path) if path.is_dir() and not path.is_symlink() else path.unlink()


def foxglove_process(cfg, args, run_dir: Path, params: Path, ros_args=()) -> list[NodeProcess]:
    """``--foxglove``: the live bridge (:mod:`.foxglove`) as one more supervised process, in
    the graph's domain but without its remaps or namespace (it serves every topic as found)."""
    if args.foxglove is None or foxglove_view.applies(args, ros_args):
        return []  # the composed process feeds a bridge of its own from its recorder
    bridge = ['--port', str(args.foxglove), '--address', args.foxglove_address]
    bridge += ['--sim-time'] if cfg.ros.mode == 'lockstep' else []
    return [NodeProcess('foxglove', 'diffbot_interception.foxglove', [], params, run_dir, False,
                        args=bridge)]


def node_processes(cfg, args, run_dir: Path, params: Path, ros_args, topics) -> list[NodeProcess]:
    if args.excite:
        return excite.processes(args, run_dir, params, ros_args)
    sim_time = cfg.ros.mode == 'lockstep' or args.sim_time
    names = [n for n in NODES if not (args.no_plant and n == 'plant')]
    if args.composed is True:
        recorded = [topics[t] for t in GRAPH_TOPICS] if ros_args else None
        return [composed_process(names, None if args.no_record else run_dir / 'bag', sim_time,
                                 params, run_dir, extra=ros_args, topics=recorded)]
    procs = [] if args.no_record else [recorder_process(run_dir, params, ros_args, topics,
                                                        args.sim_time)]
    if args.composed == CHAIN:
        return procs + [composed_process(names, None, sim_time, params, run_dir, extra=ros_args)]
    for name in names:
        procs.append(NodeProcess(name, f'diffbot_interception.nodes.{name}_node',
                                 list(ros_args) + lifecycle_args(args, name),
                                 params, run_dir, args.sim_time or (sim_time and name != 'plant')))
    return procs


def give_rt_priority(cfg, procs) -> None:
    """ros.rt_priority (realtime): SCHED_FIFO for the control chain's processes, not for the
    recorder, the Foxglove bridge or follow_path (nodes/rt_sched.py)."""
    priority = rt_sched.chain_priority(cfg)
    chain = [p for p in procs if p.name in NODES or p.name == COMPOSED_NAME]
    for p in chain if priority else ():
        p.rt_priority = priority
    if priority and chain:
        print(f'bringup: SCHED_FIFO {priority} for {", ".join(p.name for p in chain)} '
              '(ros.rt_priority; the recorder at normal priority)', flush=True)


def lifecycle_args(args, name: str) -> list:
    """--lifecycle unconfigured: a managed node waits for a lifecycle manager."""
    unconfigured = getattr(args, 'lifecycle', 'active') == 'unconfigured'
    return ['-p', 'autostart:=false'] if unconfigured and name in MANAGED else []


def check_lifecycle(args, cfg) -> None:
    """--lifecycle unconfigured: realtime, one process per node (ArgumentError, exit 2)."""
    if getattr(args, 'lifecycle', 'active') == 'active':
        return
    if cfg.ros.mode != 'realtime':
        raise ArgumentError('--lifecycle unconfigured is for realtime mode (--no-plant or --mode '
                            'realtime): in lockstep the nodes are not managed, the plant owns time')
    if args.composed is not False or args.excite:
        raise ArgumentError('--lifecycle unconfigured needs --processes (the default with '
                            '--no-plant) and no --excite')


def recorder_process(run_dir: Path, params: Path, ros_args, topics, sim_time=False) -> NodeProcess:
    """The recorder in a process of its own (``--processes``, ``--chain``); on /clock with
    ``sim_time`` (an outside simulator's)."""
    extra = ['-p', f'bag_path:={run_dir / "bag"}']
    if ros_args:  # remapped or namespaced: this graph's topics only, not another's
        extra += ['-p', 'topics:=[' + ','.join(f"'{topics[t]}'" for t in GRAPH_TOPICS) + ']']
    return NodeProcess('recorder', 'diffbot_interception.nodes.recorder_node',
                       [*ros_args, *extra], params, run_dir, sim_time)


def _warn_without_limits(cfg) -> None:
    flat = cfg.flat()
    unset = [k for k in LIMITS if math.isnan(flat[k])]
    if unset:
        print(f'bringup: warning: no command limits: {", ".join(unset)} not set, so the '
              'controller may command any speed and acceleration to your robot; set them '
              '(--set limits.v_max=0.5 ...) or start from config/real_robot.yaml',
              file=sys.stderr, flush=True)


@dataclass(frozen=True)
class Launch:
    """What :func:`setup` checked: config, run directory, ROS environment, namespace,
    the nodes' ROS arguments and ``{topic as the nodes name it: resolved name}``."""

    cfg: object
    run_dir: Path
    graph: object
    namespace: str
    ros_args: list
    topics: dict
    qos: dict  # qos_overrides.* for the nodes, from the config file and --set


def setup(args) -> Launch:
    """Everything checked before a node starts. Raises ConfigError or ArgumentError (exit 2)."""
    source = ConfigSource.read(args)
    cfg = resolve_config(args, source)
    if args.excite:
        excite.check(args)
    check_lifecycle(args, cfg)
    if args.standing:
        standing.check(args, source.file, source.overrides)
    check_reference(cfg)
    namespace = normalise_namespace(args.namespace)
    remaps = [parse_remap(item) for item in args.remap]
    lockstep_sim = cfg.ros.mode == 'lockstep' and not args.no_plant
    graph = resolve_environment(os.environ, args.domain_id, args.discovery_range, lockstep_sim)
    stamp = datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    name = f'{cfg.scenario.trajectory}_{cfg.strategy.name}_{cfg.controller.name}'
    name = 'excite' if args.excite else name
    run_dir = args.out or Path('runs') / f'{stamp}_{name}'
    topics = {t: resolve_topic(t, namespace, remaps) for t in GRAPH_TOPICS}
    qos = source.qos()
    for key, value in qos.items():
        check_qos_override(key, value, set(topics.values()))
    prepare_run_dir(run_dir, args.overwrite)  # last: nothing is deleted for a run that cannot start
    return Launch(cfg, run_dir, graph, namespace, ros_arguments(namespace, remaps), topics, qos)


def default_layout(args):
    """``args`` with ``composed`` set when no option chose: in simulation every node and the
    recorder in one process (True); with --no-plant one process per node (False): a robot
    keeps the isolation until a quiet-machine benchmark shows what --chain buys it (README,
    "The robot's loop")."""
    if args.composed is None:
        args.composed = not args.no_plant
    return args


def main(argv=None) -> int:
    t_begin = time.monotonic()
    args = default_layout(build_parser().parse_args(argv))
    if args.foxglove is not None and not 0 <= args.foxglove <= 65535:
        print(f'bringup: error: --foxglove {args.foxglove}: allowed port 0-65535',
              file=sys.stderr)
        return 2
    try:
        launch = setup(args)
    except (ConfigError, ArgumentError, PathError) as exc:
        print(f'bringup: error: {exc}', file=sys.stderr)
        return 2
    cfg, run_dir = launch.cfg, launch.run_dir
    if args.no_plant and not args.excite:
        _warn_without_limits(cfg)
    (run_dir / 'logs').mkdir(parents=True, exist_ok=True)
    if args.no_record is False:
        cfg = cfg.replace(**{'ros.wait_for_subscribers': max(cfg.ros.wait_for_subscribers, 1)})
    if args.standing:
        cfg = cfg.replace(**standing.overrides(run_dir))
    params = run_dir / 'params.yaml'
    dump_config(cfg, params, extra=launch.qos)
    env = dict(launch.graph.apply(os.environ), PYTHONUNBUFFERED='1', RCUTILS_COLORIZED_OUTPUT='0')
    name = f'{cfg.scenario.trajectory}_{cfg.strategy.name}_{cfg.controller.name}'
    how = {True: 'composed', False: 'processes', CHAIN: 'chain composed, recorder apart'}[
        False if args.excite else args.composed]  # --excite: the excite node and the recorder
    print(f'bringup: {name}, mode {cfg.ros.mode}, {how}, {launch.graph.describe()}, namespace '
          f'{launch.namespace}, run directory {run_dir}', flush=True)
    procs = foxglove_process(cfg, args, run_dir, params, launch.ros_args)
    procs += node_processes(cfg, args, run_dir, params, launch.ros_args, launch.topics)
    give_rt_priority(cfg, procs)
    if foxglove_view.applies(args, launch.ros_args):  # the live view on the recorder's stream
        procs[0].args += foxglove_view.composed_arguments(args)
    if args.standing:
        procs.append(standing.follow_path_process(
            launch.ros_args + lifecycle_args(args, 'follow_path'), params, run_dir))
    warm = report_warm.start(args, cfg.ros.mode)  # the report's imports while the graph runs (issue 25)
    status = supervise(cfg, args, procs, env)
    report_warm.wait(warm)
    _report_stop(status.stop_times)
    if status.failed:
        print(f'bringup: {status.message}', file=sys.stderr)
        return 1
    t_graph = time.monotonic()
    if args.standing:   # a session, not a timed experiment: its report is per navigation
        print(standing.summary(run_dir), flush=True)
        return 130 if status.interrupted else 0
    code = finish_run(cfg, run_dir, args, launch.topics)
    print(f'bringup: wall {time.monotonic() - t_begin:.1f} s: graph {t_graph - t_begin:.1f} s '
          f'(start, scenario, stop), report {time.monotonic() - t_graph:.1f} s', flush=True)
    report_warm.freeze()  # the interpreter's exit then skips a last collection (~0.5 s)
    if status.interrupted:
        return 130
    return code


def _report_stop(times) -> None:
    """How long the stop took, and what had to be killed."""
    if times.get('killed'):
        print(f'bringup: killed after the stop budget: {", ".join(times["killed"])}'
              + (' (the bag may need: diffbot bag-repair)' if 'recorder' in times['killed'] else ''),
              file=sys.stderr, flush=True)
    elif 'recorder' in times:  # composed: one process, no separate 'nodes' phase
        nodes = f'nodes stopped in {times["nodes"]:.2f} s, ' if 'nodes' in times else ''
        print(f'bringup: {nodes}recorder finalised the bag in {times["recorder"]:.2f} s',
              flush=True)


def supervise(cfg, args, procs, env):
    """Run the processes to the end of the scenario; in lockstep with a stall watch."""
    end_node = None if args.no_plant else ('composed' if args.composed else 'plant')
    wall_limit = None
    if args.excite:
        end_node, wall_limit = 'excite', excite.wall_limit(args)
    elif args.sim_time or args.standing:
        wall_limit = None  # sim time: the duration is /clock's; standing: until Ctrl-C/SIGTERM
    elif args.no_plant:
        wall_limit = cfg.ros.start_time - time.time() + cfg.scenario.duration
    elif cfg.ros.mode == 'realtime':
        wall_limit = cfg.ros.start_time - time.time() + cfg.scenario.duration + 30.0
    progress_dir, stall = None, None
    if cfg.ros.mode == 'lockstep' and not args.no_plant:
        progress_dir = tempfile.mkdtemp(prefix='diffbot-progress-')
        env = dict(env, **{PROGRESS_ENV: progress_dir})
        stall = StallWatch(progress_dir, cfg.ros.lockstep_stall_timeout,
                           start_grace=0.4 * len(procs) + 10.0)
    # realtime on a path: the reference node ends the run at the goal (also with a real robot)
    also_end = ()
    if cfg.ros.mode == 'realtime' and cfg.scenario.trajectory == 'path' and not args.standing:
        also_end = ('composed',) if args.composed else ('reference',)
    try:
        watch = None
        if args.standing:
            member = 'composed' if args.composed else 'reference'
            watch = standing.NavigationLines(next(p for p in procs if p.name == member).log_path)
        return Supervisor(procs, env, end_node=end_node, wall_limit=wall_limit, stall=stall,
                          also_end=also_end, watch=watch).run()
    finally:
        if progress_dir is not None:
            shutil.rmtree(progress_dir, ignore_errors=True)


def finish_run(cfg, run_dir: Path, args, topics=None) -> int:
    """Report on the bag: metrics.json, figures, the printed table."""
    if args.excite:
        return excite.finish(run_dir, args, topics)
    if args.no_record:
        print(f'bringup: done (no recording); run directory {run_dir}')
        return 0
    from diffbot_interception.tools.bag_metrics import report_bag
    from diffbot_interception.tools.results import format_table
    try:
        names = {f'/{t}': topics[t] for t in REPORT_TOPICS} if topics else None
        runs = report_bag(run_dir / 'bag', cfg, run_dir, source='bringup', topics=names,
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

"""The short form of a README command of ours: what the test runs in its place, and why.

A README command runs as written but shorter and inside the test's workspace (a
temporary directory holding a ``config`` link to the repository's ``config/``, so the
README's relative paths mean the same): bringup gets ``--duration`` of a fraction of a
second (lockstep) or a second (realtime, ``--startup-delay 3``), ``--no-figures``, an
``--out`` of its own and the test's ``--domain-id``; ``diffbot simulate`` a short
``--duration``; ``tune``, ``reproduce`` and ``study`` a copy of their config or spec with a
short ``scenario.duration`` (and two samples; ``tune`` a swarm of 4 for 2 iterations,
``reproduce --quick``); every ``--out`` is moved into the workspace.  Placeholders
(``runs/<run>/bag``, a ``runs/.../bag`` that is not there) become a bag a previous
command produced: the excitation's for ``identify``, a lockstep run's for the others;
``bag-repair`` gets a copy of a bag cut short as a killed recorder leaves it;
``route.csv`` (the user's waypoints) is written, ``tuned_<strategy>_<controller>.yaml``
made by ``diffbot tune``.  What cannot run here is `ParseOnly`, with the reason: a command
that drives a real robot (``--no-plant`` without ``--excite``), one that waits for a
planner's path, ``ros2 run`` (no ros2 CLI).  ``bringup --excite`` runs against the
stand-in driver (diffbot_interception/testing/standin.py: its own velocity loop, not our plant).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

LOCKSTEP_DURATION = 0.3  # [s] scenario time of a lockstep bringup
REALTIME_DURATION = 1.0  # [s] of a realtime bringup, after STARTUP_DELAY
STARTUP_DELAY = 3.0  # [s] for the realtime nodes to start and discover each other
EXCITE_DURATION = 12.0  # [s] bringup takes 10, but identify wants commands over 10 s
OFFLINE_DURATION = 0.5  # [s] scenario time of the offline tools
RUN_BAG = re.compile(r'^runs/[^/]+/bag(/.*)?$')
ROUTE_CSV = 'x,y\n0,0\n1,0\n2,0.5\n3,1.5\n'  # the user's waypoints, as route.csv
#: the user's rosbag2 QoS overrides, as qos_overrides.yaml (mcap_replay)
QOS_OVERRIDES = '/odom:\n  history: keep_last\n  depth: 10\n  reliability: best_effort\n'
#: mcap_replay options that play until stopped (Ctrl-C, a service call)
REPLAY_UNTIL_STOPPED = ('--loop', '-l', '--start-paused', '-p')
REPLAY_OFFSET = 0.1  # [s] the longest --start-offset inside a short run's bag


@dataclass
class Plan:
    """A subprocess to run: arguments after the executable, what it must leave behind."""

    args: list
    products: list = field(default_factory=list)  # paths (in the workspace) that must exist
    stdout_has: str = ''
    driver: bool = False  # the stand-in driver runs in the command's domain meanwhile
    timeout: float = 90.0


@dataclass
class ParseOnly:
    """Not run here (``reason``); its arguments are parsed and ``--help`` is run instead."""

    reason: str


def option(args: list, name: str):
    """The value after ``name`` in ``args`` (None if absent)."""
    return args[args.index(name) + 1] if name in args and args.index(name) + 1 < len(args) \
        else None


def set_option(args: list, name: str, value=None) -> list:
    """``args`` with ``name value`` (or the flag ``name``) replacing any given one."""
    out = list(args)
    if name in out:
        i = out.index(name)
        del out[i:i + (1 if value is None else 2)]
    return out + ([name] if value is None else [name, str(value)])


def replay_plan(args: list):
    """mcap_replay's short form: it plays the short run's bag; one that plays until
    stopped is `ParseOnly` (test/test_replay_parity.py drives those), a ``--start-offset``
    beyond the short bag becomes `REPLAY_OFFSET`."""
    if any(a in REPLAY_UNTIL_STOPPED for a in args):
        return ParseOnly('plays until stopped (Ctrl-C or a service call): '
                         'test/test_replay_parity.py runs it')
    offset = option(args, '--start-offset')
    if offset is not None:
        args = set_option(args, '--start-offset', min(float(offset), REPLAY_OFFSET))
    return Plan(args, stdout_has='published')


def short_yaml(src: Path, dst: Path, edit) -> Path:
    """Copy a YAML file with ``edit(data)`` applied; relative file names made absolute."""
    data = yaml.safe_load(src.read_text())
    edit(data)
    dst.write_text(yaml.safe_dump(data, sort_keys=False))
    return dst


def short_config(src: Path, dst: Path, duration: float = OFFLINE_DURATION) -> Path:
    """A params file as ``src`` with ``scenario.duration`` set (path.file kept absolute)."""
    def edit(data):
        params = data['/**']['ros__parameters']
        params.setdefault('scenario', {})['duration'] = duration
        file = params.get('path', {}).get('file')
        if file and not Path(file).is_absolute():
            params['path']['file'] = str((src.parent / file).resolve())
    return short_yaml(src, dst, edit)


def short_spec(src: Path, dst: Path) -> Path:
    """A study spec as ``src`` with 2 samples and a short scenario, its base made absolute."""
    def edit(data):
        data['samples'] = 2
        data['set'] = dict(data.get('set') or {}, **{'scenario.duration': OFFLINE_DURATION})
        data.pop('chunk', None)
        for key in ('base',):
            if key in data and not Path(data[key]).is_absolute():
                data[key] = str((src.parent / data[key]).resolve())
        for combo in data.get('combos', []):
            if 'config' in combo and not Path(combo['config']).is_absolute():
                combo['config'] = str((src.parent / combo['config']).resolve())
    return short_yaml(src, dst, edit)


def bringup_plan(args: list, parsed, cfg, ws) -> Plan | ParseOnly:
    """bringup's short form (``parsed``: its Namespace, ``cfg``: its resolved Config)."""
    if parsed.excite:
        driver = True
    elif parsed.no_plant:
        return ParseOnly('drives a real robot: it needs the robot\'s driver (cmd_vel in, '
                         'odom out) and free floor')
    elif cfg.scenario.trajectory == 'path' and not cfg.path.file:
        return ParseOnly("waits for a planner's nav_msgs/Path on the path topic")
    else:
        driver = False
    out = ws.fresh('run')
    realtime = cfg.ros.mode == 'realtime'
    duration = EXCITE_DURATION if parsed.excite else \
        REALTIME_DURATION if realtime else LOCKSTEP_DURATION
    args = set_option(args, '--duration', duration)
    args = set_option(set_option(args, '--out', out), '--no-figures')
    if realtime:
        args = set_option(args, '--startup-delay', STARTUP_DELAY)
    products = [] if parsed.no_record else [out / 'bag' / 'metadata.yaml']
    if not parsed.excite:
        products.append(out / 'metrics.json')
    return Plan(args, products, driver=driver, timeout=120.0)


def diffbot_plan(args: list, parsed, ws) -> Plan:
    """``diffbot <sub>``'s short form (``parsed``: its Namespace)."""
    sub, args = args[0], list(args)
    out = ws.fresh(sub)
    if sub == 'simulate':
        args = set_option(set_option(args, '--duration', OFFLINE_DURATION), '--no-figures')
        return Plan(set_option(args, '--out', out), [out / 'metrics.json'])
    if sub == 'tune':
        args = set_option(args, '--config', ws.short_config(parsed.config))
        args = set_option(set_option(args, '--swarm', 4), '--max-iterations', 2)
        out = out.with_suffix('.yaml')
        return Plan(set_option(args, '--out', out), [out])
    if sub == 'reproduce':
        args = set_option(args, '--config', ws.short_config(parsed.config))
        args = set_option(set_option(args, '--quick'), '--no-figures')
        return Plan(set_option(args, '--out', out), [out / 'REPRODUCTION.md',
                                                     out / 'reproduction.json'])
    if sub == 'study':
        args[1] = str(ws.short_spec(Path(parsed.spec)))
        args = set_option(set_option(args, '--out', out), '--no-figures')
        return Plan(args, [out / 'summary.json', out / 'samples.csv'])
    if sub == 'report':
        args = set_option(set_option(args, '--out', out), '--no-figures')
        return Plan(args, [out / 'metrics.json'])
    if sub == 'identify':
        out = out.with_suffix('.yaml')
        return Plan(set_option(args, '--out', out), [out])
    if sub == 'bag-repair':
        return Plan(args, [Path(args[1]) / 'metadata.yaml'], stdout_has='/odom: ')
    raise LookupError(f'diffbot {sub}: no short form known; add one to readme_shortform')


def default_out(exe: str, args: list) -> str | None:
    """The file a command writes when it has no ``--out`` (tune, identify), if it says."""
    if exe != 'diffbot' or not args:
        return None
    if args[0] == 'identify':
        return 'robot.yaml'
    if args[0] == 'tune' and option(args, '--strategy') and option(args, '--controller'):
        return f'tuned_{option(args, "--strategy")}_{option(args, "--controller")}.yaml'
    return None


def make_input(word: str, ws) -> None:
    """Write a file the README expects the user to have (``route.csv``), or have
    ``diffbot tune`` or ``identify`` write one their output's default name names."""
    path = ws.root / word
    if not word or path.exists():
        return
    if path.name in ws.inputs:
        ws.inputs[path.name](path)
    elif re.fullmatch(r'tuned_\w+_(fosmc|hptc|kanayama)\.yaml', path.name):
        ws.tuned(path)
    elif path.name == 'robot.yaml':
        ws.identified(path)


def aliased(word: str, ws) -> str:
    """``word`` (or the value of a ``KEY=VALUE``) with a name an earlier command's ``--out``
    gave replaced by where that output was written (a directory's name also as a prefix)."""
    key, value = ('', word) if '=' not in word or word.startswith('-') else \
        (word.partition('=')[0] + '=', word.partition('=')[2])
    for name, path in ws.aliases.items():
        name = name.rstrip('/')
        if value == name or value.startswith(name + '/'):
            return key + str(path) + value[len(name):]
    return word


def substitute(exe: str, args: list, ws) -> list:
    """``args`` with placeholders and absent run bags replaced by the workspace's bags,
    the user's input files made."""
    sub = args[0] if exe == 'diffbot' and args else ''
    out = []
    for i, word in enumerate(args):
        if i and args[i - 1] == '--out':  # what the command writes, not what it reads
            out.append(word)
            continue
        word = aliased(word, ws)
        bag = RUN_BAG.match(word)
        if ('<' in word and '>' in word) or (bag and not (ws.root / word).exists()):
            source = ws.excite_bag() if sub == 'identify' else ws.bag()
            word = str(ws.cut_bag(source) if sub == 'bag-repair' else source)
        else:
            make_input(word.split('=', 1)[-1], ws)  # a file, or a --set item's value
        out.append(word)
    return out

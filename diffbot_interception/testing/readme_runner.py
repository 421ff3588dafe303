"""Run a README command of ours: its parser, its short form in a workspace, its products.

`parse` reads a command's arguments with the executable's own parser (``build_parser()``
of the module setup.py's EXECUTABLES names), `names_exist` checks a fragment's
subcommand and options, `run_ours` runs the short form (`readme_shortform`) as a
subprocess of the venv's console script in a ROS domain of its own (the graph harness:
`GraphProcess`, `next_domain`) inside a `Workspace`, or ``--help`` where it cannot run
here, and fails naming the README line when the command is refused or fails.
"""
from __future__ import annotations

import contextlib
import importlib
import io
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from diffbot_interception.testing import readme_shortform as short
from diffbot_interception.testing.readme_commands import OURS, REPO, Command
from diffbot_interception.testing.rosgraph import GraphProcess, next_domain

HERE = Path(__file__).resolve().parent
BIN = Path(sys.executable).parent  # the venv's console scripts: .venv/bin/X


def parser_of(exe: str):
    """The executable's argparse parser, or None for a node that takes ROS arguments only."""
    module = importlib.import_module(OURS[exe].split(':')[0])
    return module.build_parser() if hasattr(module, 'build_parser') else None


def own_args(exe: str, args) -> list:
    """The arguments its parser sees: ROS arguments removed as its main() does (mcap_replay:
    up to ``--``; a node: rclpy's ``remove_ros_args``; bringup and diffbot take none)."""
    args = list(args)
    if exe == 'mcap_replay':
        from diffbot_interception.nodes.replay import split_ros_args
        return split_ros_args(args)[0]
    if exe.endswith('_node'):
        from rclpy.utilities import remove_ros_args
        return remove_ros_args([exe] + args)[1:]
    return args


def parse(exe: str, args, cmd: Command):
    """The Namespace of ``args``; the test fails with argparse's message on a refusal."""
    parser, err = parser_of(exe), io.StringIO()
    rest = own_args(exe, args)
    if parser is None:
        assert not rest, f'{cmd.id}: {exe} takes ROS arguments only, not {rest}'
        return None
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            return parser.parse_args(rest)
    except SystemExit as exc:
        if exc.code == 0:  # --help
            return None
        pytest.fail(f'{cmd.id}: {exe} refuses its arguments: {err.getvalue().strip()}')


def names_exist(exe: str, args, cmd: Command) -> None:
    """A fragment's subcommand and options exist in the executable's parser."""
    parser = parser_of(exe)
    words = [w.strip('[]') for w in own_args(exe, args)]
    if parser is None:
        assert not words, f'{cmd.id}: {exe} takes ROS arguments only'
        return
    subs = [a for a in parser._actions if a.__class__.__name__ == '_SubParsersAction']
    if subs and words:
        assert words[0] in subs[0].choices, \
            f'{cmd.id}: {exe} has no subcommand {words[0]!r} ({", ".join(subs[0].choices)})'
        parser, words = subs[0].choices[words[0]], words[1:]
    for word in words:
        if word.startswith('-') and word not in ('-', '--'):
            name = word.split('=', 1)[0]
            assert name in parser._option_string_actions, \
                f'{cmd.id}: {parser.prog} has no option {name}'


class Workspace:
    """The test's directory: ``config`` linked to the repository's, the bags and files
    the commands produce, kept for later commands (a report reads a run's bag)."""

    def __init__(self, root: Path):
        """``root``: an empty directory (pytest's tmp_path)."""
        self.root, self.count, self.bags = root, 0, {}
        self.aliases = {}  # {a README name of an output (--out FILE): where it was written}
        (root / 'config').symlink_to(REPO / 'config')
        self.inputs = {'route.csv': lambda p: p.write_text(short.ROUTE_CSV),
                       'qos_overrides.yaml': lambda p: p.write_text(short.QOS_OVERRIDES)}

    def fresh(self, name: str) -> Path:
        """A new path ``out/NN_<name>`` in the workspace (numbered: no two commands share)."""
        self.count += 1
        (self.root / 'out').mkdir(exist_ok=True)
        return self.root / 'out' / f'{self.count:02d}_{name}'

    def short_config(self, config) -> Path:
        """A short copy of ``config`` (a workspace-relative name; default the paper's)."""
        src = Path(config) if config else REPO / 'config' / 'paper_circle.yaml'
        src = src if src.is_absolute() else self.root / src
        return short.short_config(src, self.fresh('config').with_suffix('.yaml'))

    def short_spec(self, spec: Path) -> Path:
        """A short copy of a study spec (2 samples)."""
        src = spec if spec.is_absolute() else self.root / spec
        return short.short_spec(src, self.fresh('spec').with_suffix('.yaml'))

    def cut_bag(self, bag: Path) -> Path:
        """A copy of ``bag`` as a killed recorder leaves it: no metadata.yaml, the MCAP
        file cut short (no summary, no footer), for bag-repair."""
        dst = self.fresh('bag_cut')
        shutil.copytree(bag, dst)
        (dst / 'metadata.yaml').unlink()
        mcap = dst / 'bag_0.mcap'
        with open(mcap, 'r+b') as fh:
            fh.truncate(mcap.stat().st_size * 3 // 4)
        return dst

    def produced(self, plan, parsed) -> None:
        """Remember the bag of a bringup run: the excitation's, or a lockstep run's."""
        bag = next((p.parent for p in plan.products if p.parent.name == 'bag'), None)
        if bag is not None and parsed is not None:
            self.bags.setdefault('excite' if parsed.excite else 'run', bag)

    def given(self, cmd: Command, args, run_dir: Path, stdout: str) -> None:
        """Take a bringup run made elsewhere (``run_dir``, its ``stdout``) as README command
        ``cmd``'s (``args``, run as written but for --out): its bag for later commands."""
        bag = run_dir / 'bag'
        assert (bag / 'metadata.yaml').exists() and '/odom' in recorded_topics(bag), \
            f'{cmd.id}: no bag with /odom in {run_dir}\n{stdout[-3000:]}'
        parsed = parse('bringup', list(args), cmd)
        self.bags.setdefault('excite' if parsed.excite else 'run', bag)
        self.aliases[short.option(list(args), '--out')] = run_dir

    def _bringup(self, key: str, *args) -> Path:
        """The bag ``key`` ('run' or 'excite'); bringup ``args`` runs first if none yet."""
        if key not in self.bags:
            cmd = Command(0, f'(workspace) bringup {" ".join(args)}', ('bringup', *args))
            run_ours(cmd, 'bringup', list(args), self)
        return self.bags[key]

    def bag(self) -> Path:
        """A bag of a bringup run (a README command's, else a lockstep paper run's)."""
        return self._bringup('run', '--config', 'config/paper_circle.yaml')

    def excite_bag(self) -> Path:
        """A bag of bringup's excitation of the stand-in driver (the README's, else one)."""
        return self._bringup('excite', '--no-plant', '--excite', '--v-max', '0.5',
                             '--w-max', '1.5')

    def identified(self, path: Path) -> None:
        """``diffbot identify`` of the excitation's bag writes ``path``."""
        cmd = Command(0, f'(workspace) diffbot identify -> {path.name}', ('diffbot', 'identify'))
        execute(cmd, 'diffbot', self, short.Plan(['identify', str(self.excite_bag()), '--out',
                                                  str(path)], [path]))

    def tuned(self, path: Path) -> None:
        """``diffbot tune`` writes ``path``, ``tuned_<strategy>_<controller>.yaml``."""
        strategy, controller = path.stem.removeprefix('tuned_').rsplit('_', 1)
        cmd = Command(0, f'(workspace) diffbot tune -> {path.name}', ('diffbot', 'tune'))
        args = ['tune', '--config', 'config/paper_circle.yaml', '--strategy', strategy,
                '--controller', controller]
        plan = short.diffbot_plan(args, parse('diffbot', args, cmd), self)
        plan.args, plan.products = short.set_option(plan.args, '--out', path), [path]
        execute(cmd, 'diffbot', self, plan)


def execute(cmd: Command, exe: str, ws: Workspace, plan: short.Plan) -> str:
    """Run ``exe`` with the plan's arguments in the workspace, in a ROS domain of its own
    (with the stand-in driver if the plan says so): exit 0, the products, the output."""
    domain, args, root, stand_in = next_domain(), list(plan.args), ws.root, None
    if exe == 'bringup' and '--help' not in args:
        args = short.set_option(args, '--domain-id', domain)
    if plan.driver:
        stand_in = GraphProcess([sys.executable, str(HERE / 'standin.py'), '--seed', '3'],
                                domain, log=root / f'standin_{domain}.log')
    try:
        with GraphProcess([str(BIN / exe), *map(str, args)], domain, cwd=root, text=True,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE) as proc:
            try:
                out, err = proc.communicate(timeout=plan.timeout)
            except subprocess.TimeoutExpired:
                proc.stop()
                out, err = proc.drained
                pytest.fail(f'{cmd.id}: not done within {plan.timeout:g} s\n'
                            f'{out[-2000:]}{err[-2000:]}')
    finally:
        if stand_in is not None:
            stand_in.stop(timeout=10)
    shown = f'{cmd.id}\nran: {exe} {" ".join(map(str, args))}\n{out[-3000:]}\n{err[-3000:]}'
    assert proc.returncode == 0, shown
    for product in map(Path, plan.products):
        assert product.exists(), f'{product} not written\n{shown}'
        if product.name == 'metrics.json':
            assert json.loads(product.read_text())['runs'], shown
        if product.name == 'metadata.yaml':
            assert '/odom' in recorded_topics(product.parent), f'no /odom in the bag\n{shown}'
    assert plan.stdout_has in out, shown
    return out


def recorded_topics(bag: Path) -> set:
    """Topics with messages in a bag directory, read by mcap_ros2 (an independent decoder)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    topics = set()
    for path in sorted(bag.glob('*.mcap')):
        with open(path, 'rb') as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            topics |= {channel.topic for _, channel, _, msg in reader.iter_decoded_messages()
                       if msg is not None}
    return topics


def plan_for(cmd: Command, exe: str, args: list, parsed, ws: Workspace):
    """The `short.Plan` of a command of ours, or `short.ParseOnly` with the reason."""
    if any(a in ('-h', '--help') for a in args):
        return short.Plan(args, stdout_has='usage:')
    if cmd.argv[:2] == ('ros2', 'run'):
        return short.ParseOnly('ros2 run needs the ros2 CLI of a full ROS 2 install')
    if exe == 'bringup':
        from diffbot_interception.core.params import ConfigError
        from diffbot_interception.launch.bringup import ConfigSource, resolve_config
        with contextlib.chdir(ws.root):
            try:
                cfg = resolve_config(parsed, ConfigSource.read(parsed))
            except ConfigError as exc:
                pytest.fail(f'{cmd.id}: bringup refuses it: {exc}')
        return short.bringup_plan(args, parsed, cfg, ws)
    if exe == 'diffbot':
        return short.diffbot_plan(args, parsed, ws)
    if exe == 'mcap_replay':
        return short.replay_plan(args)
    return short.ParseOnly(f'{exe} is one node of the graph (or drives a robot) alone')


def run_ours(cmd: Command, exe: str, args, ws: Workspace) -> None:
    """Run one command of ours in its short form, or --help where it cannot run here; what
    it writes is found by later commands under the name the README gave it (``--out``)."""
    written = short.option(list(args), '--out') or short.default_out(exe, list(args))
    args = short.substitute(exe, list(args), ws)
    parsed = parse(exe, args, cmd)
    plan = plan_for(cmd, exe, args, parsed, ws)
    if isinstance(plan, short.ParseOnly):
        sub = [args[0]] if exe == 'diffbot' else []
        if parser_of(exe) is not None:
            execute(cmd, exe, ws, short.Plan([*sub, '--help'], stdout_has='usage:'))
        return
    execute(cmd, exe, ws, plan)
    ws.produced(plan, parsed if exe == 'bringup' else None)
    if written and short.option(plan.args, '--out'):
        ws.aliases[written] = Path(short.option(plan.args, '--out'))

"""The README stays true: every command line in it runs here, or is known not to.

The commands are read from README.md by ``readme_commands`` (its docstring gives the
rules: ``sh``/``bash``/``console`` blocks, unlabelled blocks whose first line is a command,
``\\`` continuations, ``#`` comments, inline backtick spans that start with one of our
executables or ``make``).  Each falls in a class or the test fails naming it:

- **ours** (setup.py's EXECUTABLES, also as ``.venv/bin/X`` or ``ros2 run
  diffbot_interception X``): its arguments are parsed by the executable's own parser
  (``build_parser()``; for a fragment in running text, every subcommand and option it
  names must exist); a fenced one then runs for real in its short form
  (``readme_shortform``: shorter, in a temporary directory, a ROS domain of its own with
  localhost-only discovery, through the graph harness) and must exit 0 leaving its
  products; one that cannot run here (a robot's driver, a planner, the ros2 CLI) runs
  ``--help`` and is checked by bringup's own config resolution as well;
- **make**: the target exists and its recipe calls what the README says
  (`MAKE_TARGETS`); ``make run``'s recipe runs in its short form; ``make test`` is not
  run from within the tests;
- **external** (``readme_commands.EXTERNAL``): not run, with the reason beside it.

Here (conftest's SERIAL pass) run the commands of ours that run in wall time or on what such
a run made (``readme_commands.wall_time``: realtime graphs, the robot's side, the excitation
and identify / tune on its bag); the others (lockstep runs, the offline tools, replay) and
the make targets run in test_readme_offline.py, in the parallel pass, with a workspace of
their own.

Graph parts: each graph runs in a ROS domain this test process claimed
(``diffbot_interception.testing.domains``: a lock file per id), so other test processes
(xdist workers, other checkouts) never share it.
"""
from __future__ import annotations

import re

import pytest

from diffbot_interception.testing.readme_commands import (
    EXTERNAL,
    REPO,
    Command,
    classify,
    fenced_commands,
    inline_commands,
    readme_commands,
    wall_time,
)
from diffbot_interception.testing.readme_runner import Workspace, names_exist, parse, run_ours
from diffbot_interception.testing.robotgraph import README_EXCITE, README_IDENTIFY

pytestmark = pytest.mark.timeout(150)
COMMANDS = readme_commands()
#: make target -> (words its recipe must hold, whether the test runs the recipe)
MAKE_TARGETS = {
    'run': (('bringup',), True),  # "the paper scenario as a ROS graph (bringup)"
    # "the test suite" (both pytest passes: testing/passes.py); not from within it
    'test': (('-m', 'diffbot_interception.testing.passes'), False),
    'check': (('-m', 'pytest', 'test/unit'), False),  # "the fast tier"; not from within it
    'bench': (('benchmarks/run_all.py',), False),  # "runs the benchmarks (writes bench.json)"
    'soak': (('benchmarks/soak.py',), False),  # "the 10-minute lockstep soak"
}


def by_class(kind, inline=None, wall=None):
    """The README's commands of class ``kind`` (fenced, inline or both; in wall time, not,
    or both) as pytest params."""
    return [pytest.param(c, id=c.id) for c in COMMANDS
            if classify(c.argv)[0] == kind and inline in (None, c.inline)
            and wall in (None, wall_time(c.argv))]


@pytest.fixture(scope='module')
def ws(tmp_path_factory) -> Workspace:
    """The workspace the module's commands share (a later command reads an earlier's bag)."""
    return Workspace(tmp_path_factory.mktemp('readme'))


def makefile() -> dict:
    """``{target: [recipe lines, variables expanded]}`` of the Makefile."""
    vars_, targets, current = {}, {}, None
    for line in (REPO / 'Makefile').read_text().splitlines():
        if line.startswith('\t') and current is not None:
            targets[current].append(line.strip())
            continue
        m = re.match(r'^([A-Za-z_]+)\s*[?:]?=\s*(.*)$', line)
        if m:
            vars_[m.group(1)] = m.group(2).strip()
        m = re.match(r'^([\w.$()/-]+)\s*:(?!=)', line)
        current = m.group(1) if m else None
        if current is not None:
            targets[current] = []

    def expand(text):
        for _ in range(5):
            text = re.sub(r'\$\((\w+)\)', lambda m: vars_.get(m.group(1), ''), text)
        return text
    return {expand(t): [expand(r) for r in rs] for t, rs in targets.items()}


SAMPLE = """
```sh
.venv/bin/bringup --duration 2 \\
    --no-figures   # a comment
FOO=1 diffbot simulate --out '/tmp/a b' && colcon build
frobnicate --now
```

```
bringup: t = 1.0 of 2.0 s
diffbot identify: error: bad
```

```
make run
```

```console
$ mcap_replay bag --rate 2
published 3 messages
```

```yaml
base: x
```
Inline `bringup --no-plant` and `diffbot study SPEC.yaml
[--out DIR]`, not `reference_node` nor ``make`` alone.
"""


def test_extraction_follows_the_documented_rules():
    fenced = fenced_commands(SAMPLE)
    assert [c.argv for c in fenced] == [
        ('.venv/bin/bringup', '--duration', '2', '--no-figures'),
        ('diffbot', 'simulate', '--out', '/tmp/a b'), ('colcon', 'build'),
        ('frobnicate', '--now'), ('make', 'run'), ('mcap_replay', 'bag', '--rate', '2')]
    assert [c.line for c in fenced] == [3, 5, 5, 6, 15, 19]
    assert fenced[1].env == {'FOO': '1'}
    assert [classify(c.argv)[0] for c in fenced] == ['ours', 'ours', 'external', None, 'make',
                                                    'ours']
    inline = inline_commands(SAMPLE)
    assert [(c.line, c.text) for c in inline] == [
        (26, 'bringup --no-plant'), (26, 'diffbot study SPEC.yaml [--out DIR]')]
    assert classify(('ros2', 'run', 'diffbot_interception', 'excite_node', '--v-max', '1')) == \
        ('ours', 'excite_node', ('--v-max', '1'))
    assert classify(('ros2', 'run', 'other_pkg', 'bringup'))[0] is None


def test_a_renamed_option_or_subcommand_fails_the_check():
    cmd = Command(1, 'sample', ())
    assert parse('bringup', ['--duration', '2', '--no-figures'], cmd).duration == 2.0
    assert parse('mcap_replay', ['bag', '--clock', '--ros-args', '-r', 'a:=b'], cmd).clock
    for exe, args in (('bringup', ['--duraton', '2']), ('diffbot', ['simulat']),
                      ('diffbot', ['tune', '--config', 'c.yaml', '--swarms', '4']),
                      ('excite_node', ['--vmax', '1', '--ros-args', '-p', 'a:=1'])):
        with pytest.raises(pytest.fail.Exception, match='refuses its arguments'):
            parse(exe, args, cmd)
    names_exist('diffbot', ['study', 'SPEC.yaml', '[--out', 'DIR]'], cmd)
    with pytest.raises(AssertionError, match='no option --outdir'):
        names_exist('diffbot', ['study', 'SPEC.yaml', '[--outdir', 'DIR]'], cmd)
    with pytest.raises(AssertionError, match='no subcommand'):
        names_exist('diffbot', ['studies'], cmd)


def test_the_readme_has_commands_to_check():
    fenced = [c for c in COMMANDS if not c.inline]
    assert len(fenced) >= 10 and any(c.argv == ('make', 'run') for c in fenced)
    assert any(classify(c.argv)[0] == 'external' for c in fenced)


@pytest.mark.parametrize('cmd', [pytest.param(c, id=c.id) for c in COMMANDS])
def test_each_command_has_a_class(cmd):
    kind = classify(cmd.argv)
    assert kind[0] is not None, (
        f'{cmd.id}: not a command this test knows; add it to readme_commands.EXTERNAL with '
        'the reason it cannot run here, or make it one of ours')
    if kind[0] == 'external':
        assert EXTERNAL[kind[1]].strip()
    if kind[0] == 'make':
        assert kind[1] in MAKE_TARGETS, f'{cmd.id}: decide what make {kind[1]} must call'


@pytest.mark.parametrize('cmd', by_class('ours', inline=True))
def test_inline_command_names_what_exists(cmd):
    _, exe, args = classify(cmd.argv)
    names_exist(exe, args, cmd)


@pytest.mark.parametrize('cmd', by_class('ours', inline=False, wall=True))
def test_command_runs(cmd, ws, request):
    _, exe, args = classify(cmd.argv)
    if exe == 'bringup' and tuple(args) == README_EXCITE:  # as written, full length: the
        ws.given(cmd, args, *request.getfixturevalue('excitation'))  # session's (test/graph/conftest.py)
        return
    if exe == 'diffbot' and tuple(args) == README_IDENTIFY and 'excite' in ws.bags and \
            ws.bags['excite'] == request.getfixturevalue('excitation')[0] / 'bag':  # of that bag
        proc, _, robot = request.getfixturevalue('identification')
        assert proc.returncode == 0 and robot.exists(), f'{cmd.id}\n{proc.stdout}{proc.stderr}'
        ws.aliases['robot.yaml'] = robot
        return
    run_ours(cmd, exe, args, ws)


def test_the_readme_excitation_is_the_shared_one():
    """The session's excitation and identification (test_identify_graph's too) are the
    README's commands."""
    assert any(classify(c.argv)[1:] == ('bringup', README_EXCITE) for c in COMMANDS)
    assert any(classify(c.argv)[1:] == ('diffbot', README_IDENTIFY) for c in COMMANDS)

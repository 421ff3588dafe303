"""The README stays true (test_readme_commands.py's rules): the commands of ours that do not
run in wall time, and the make targets.

``readme_commands.wall_time`` sorts them: lockstep runs, the offline tools (simulate, tune
on the paper's config, reproduce, study, report, bag-repair) and replay run here, in their
short form (``readme_shortform``), in a workspace of this module's own (a later command
reads an earlier's bag); their results do not depend on the machine's speed, so this file
is not in conftest's SERIAL group.  The realtime graphs, the robot's side and the
excitation (with identify and tune on its bag) run in test_readme_commands.py.
"""
from __future__ import annotations

import pytest
from test_readme_commands import MAKE_TARGETS, by_class, makefile

from diffbot_interception.testing.readme_commands import REPO, Command, classify, program_name
from diffbot_interception.testing.readme_runner import Workspace, run_ours

pytestmark = pytest.mark.timeout(150)


@pytest.fixture(scope='module')
def ws(tmp_path_factory) -> Workspace:
    """The workspace the module's commands share (a later command reads an earlier's bag)."""
    return Workspace(tmp_path_factory.mktemp('readme_offline'))


@pytest.mark.parametrize('cmd', by_class('ours', inline=False, wall=False))
def test_command_runs(cmd, ws):
    _, exe, args = classify(cmd.argv)
    run_ours(cmd, exe, args, ws)


@pytest.mark.parametrize('cmd', by_class('make'))
def test_make_target_calls_what_the_readme_says(cmd, ws):
    target = classify(cmd.argv)[1]
    recipes = makefile()
    assert target in recipes, f'{cmd.id}: the Makefile has no target {target!r}'
    words, run = MAKE_TARGETS[target]
    recipe = ' '.join(recipes[target])
    said = set(recipe.split()) | {program_name(w) for w in recipe.split()}
    for word in words:
        assert word in said, f'{cmd.id}: recipe {recipe!r} lacks {word}'
        if '/' in word:
            assert (REPO / word).exists(), f'{cmd.id}: {word} does not exist'
    if run and not cmd.inline:
        for line in recipes[target]:
            argv = tuple(line.split())
            kind = classify(argv)
            assert kind[0] == 'ours', f'{cmd.id}: recipe line {line!r} is not one of ours'
            run_ours(Command(cmd.line, line, argv), kind[1], kind[2], ws)

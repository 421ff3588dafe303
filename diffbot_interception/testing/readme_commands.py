"""The command lines of README.md, read the way a user copies them, and their classes.

Rules (what counts as a command):

- **Fenced blocks** labelled ``sh``, ``bash``, ``shell`` or ``zsh``: every line is a
  command.  ``console`` blocks: the lines after a ``$ `` prompt.  **Unlabelled blocks**
  hold commands when their first non-blank line reads as one (its program, after
  ``VAR=value`` assignments, is a known one and neither of its first two words ends
  with ``:``, which is how our programs' output lines begin: ``bringup: ...``,
  ``diffbot identify: error: ...``); otherwise they are output and skipped.  Other
  labels (``yaml``, ``text``, ...) are not commands.  So a new command belongs in an
  ``sh`` block, where an unknown program fails the test.
- A line ending in ``\\`` continues on the next; ``#`` starts a comment (outside quotes,
  as the shell reads it: ``shlex`` with comments); ``&&``, ``||``, ``;``, ``|`` and a
  trailing ``&`` separate commands; leading ``VAR=value`` words are the command's
  environment.
- **Inline** spans in single backticks (outside fenced blocks; a span may wrap a line)
  that start with one of our executables (also as ``.venv/bin/X``) or ``make`` and go on
  with at least one word (a bare name, `` `bringup` ``, is a mention), or with
  ``ros2 run diffbot_interception``.  They are often fragments
  (``bringup --no-plant``, ``diffbot study SPEC.yaml [--out DIR]``), so they are checked
  for the names they use (subcommand, options, make target), not run.

A command's class (`classify`): ``ours`` (one of setup.py's EXECUTABLES, directly, as
``.venv/bin/X`` or through ``ros2 run diffbot_interception X``), ``make`` (a target of the
Makefile) or ``external`` (a key of `EXTERNAL`, which says why it cannot run here);
anything else is ``None``: the test fails naming it.
"""
from __future__ import annotations

import ast
import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
COMMAND_LANGS = {'sh', 'bash', 'shell', 'zsh'}
SEPARATORS = {'&&', '||', ';', '|', '&'}
ROS2_RUN = ('ros2', 'run', 'diffbot_interception')
FENCE = re.compile(r'^\s*(```+|~~~+)\s*([\w+-]*)')
ASSIGNMENT = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*=')

#: commands that need a full ROS 2 install, a colcon workspace or the network, by their
#: leading words, with the reason they are not run here
EXTERNAL = {
    ('colcon',): 'colcon build needs a colcon workspace with ROS 2 Jazzy; test_packaging.py '
                 'builds the package with colcon from PyPI instead',
    ('rosdep',): "rosdep needs a ROS install, the rosdistro index and the network (apt)",
    ('source',): "sources a ROS install's or colcon workspace's setup script, which exists "
                 'only after colcon build on a full ROS 2 install',
    ('.',): "sources a ROS install's or colcon workspace's setup script (as `source`)",
    ('pip', 'install'): 'installs from the package index into the environment (network); '
                        'test_packaging.py checks `pip install .` into a fresh venv',
    ('ros2', 'launch'): 'ros2 launch and the launched package (foxglove_bridge) are not in '
                        'the PyPI wheel set: they need a full ROS 2 Jazzy install',
    ('ros2', 'bag'): 'rosbag2 and the ros2 CLI are not in the PyPI wheel set',
    ('ros2', 'param'): 'the ros2 CLI is not in the PyPI wheel set (test_live_params.py sets '
                       'parameters with rclpy\'s parameter client)',
    ('ros2', 'topic'): 'the ros2 CLI is not in the PyPI wheel set',
}


def executables() -> dict:
    """``{console script: 'module:function'}``: setup.py's EXECUTABLES, read without running it."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == 'EXECUTABLES' for t in node.targets):
            return ast.literal_eval(node.value)
    raise LookupError('setup.py has no EXECUTABLES table')


OURS = executables()


@dataclass(frozen=True)
class Command:
    """One command line of the README: where it is, as written, and its words."""

    line: int  # README line number (1-based) where the command starts
    text: str  # as written (continuations joined, comment dropped)
    argv: tuple  # words, environment assignments removed
    env: dict = field(default_factory=dict, compare=False, hash=False)
    inline: bool = False

    @property
    def id(self) -> str:
        """Test id: the README line and the command."""
        return f'README:{self.line}: {self.text}'

    @property
    def program(self) -> str:
        """The program's name: ``.venv/bin/bringup`` and ``$(BIN)/bringup`` give ``bringup``."""
        return Path(self.argv[0]).name if self.argv else ''


def program_name(word: str) -> str:
    return Path(word).name if word.startswith(('.venv/bin/', '$(BIN)/', './')) else word


def classify(argv) -> tuple:
    """``('ours', executable, arguments)``, ``('make', target)``, ``('external', key)`` or
    ``(None,)`` for an unknown command."""
    argv = tuple(argv)
    if not argv:
        return (None,)
    name = program_name(argv[0])
    if name in OURS and (name == argv[0] or argv[0].startswith(('.venv/bin/', '$(BIN)/'))):
        return ('ours', name, argv[1:])
    if argv[:3] == ROS2_RUN and len(argv) > 3 and argv[3] in OURS:
        return ('ours', argv[3], argv[4:])
    if name == 'make':
        targets = [w for w in argv[1:] if not w.startswith('-') and '=' not in w]
        return ('make', targets[0] if targets else '')
    for n in (3, 2, 1):
        if argv[:n] in EXTERNAL:
            return ('external', argv[:n])
    return (None,)



#: words of a command that runs in wall time or on what such a run made: a realtime graph,
#: the robot's side (--no-plant), the excitation of the stand-in driver and the robot.yaml /
#: tuned.yaml made from its bag, the live view
WALL_TIME = ('--no-plant', '--excite', 'realtime', 'identify', 'robot.yaml', 'tuned.yaml',
             '--foxglove')


def wall_time(argv) -> bool:
    """Whether a command (its argv) is one of `WALL_TIME`'s: test_readme_commands.py runs
    those in the serial pass (conftest.SERIAL), test_readme_offline.py the rest (lockstep
    runs, the offline tools, replay: their results do not depend on the machine's speed).
    What a command writes (``--out NAME``) does not count, what it reads does."""
    argv = [w for i, w in enumerate(argv) if not (i and argv[i - 1] == '--out')]
    words = set(argv) | {w.rpartition('=')[2] for w in argv}
    return any(w in words for w in WALL_TIME)

def split_words(text: str) -> tuple[list, bool]:
    """``shlex`` words of a shell line with its comment dropped; ``(words, ok)``."""
    try:
        return shlex.split(text, comments=True), True
    except ValueError:  # an unbalanced quote: keep the line, so the test names it
        return text.split(), False


def commands_of_line(line_no: int, text: str, inline: bool = False) -> list[Command]:
    """The commands of one (joined) shell line: split at separators, env words peeled."""
    words, _ = split_words(text)
    out, current = [], []
    for word in words + [';']:
        if word not in SEPARATORS:
            current.append(word)
            continue
        env = {}
        while current and ASSIGNMENT.match(current[0]):
            key, _, value = current.pop(0).partition('=')
            env[key] = value
        if current:
            shown = ' '.join(shlex.quote(w) for w in current)
            out.append(Command(line_no, shown, tuple(current), env, inline))
        current = []
    return out


def looks_like_command(text: str) -> bool:
    """An unlabelled block's first line reads as a command (see the module's rules)."""
    words, _ = split_words(text)
    while words and ASSIGNMENT.match(words[0]):
        words.pop(0)
    if not words or any(w.endswith(':') for w in words[:2]):
        return False
    return classify(words)[0] is not None or program_name(words[0]) in OURS


def fenced_blocks(text: str):
    """``(label, [(line number, line), ...], opening line, closing line)`` of every fenced
    block (an unclosed one ends with the file)."""
    block, label, fence, opened, no = None, '', '', 0, 0
    for no, line in enumerate(text.splitlines(), 1):
        m = FENCE.match(line)
        if block is None and m:
            block, label, fence, opened = [], m.group(2).lower(), m.group(1), no
        elif block is not None and line.strip().startswith(fence) and \
                line.strip().strip(fence[0]) == '':
            yield label, block, opened, no
            block = None
        elif block is not None:
            block.append((no, line))
    if block is not None:
        yield label, block, opened, no


def joined_lines(lines, prompt: bool = False):
    """``(line number, text)`` with ``\\`` continuations joined; with ``prompt`` only the
    lines after a ``$ `` prompt (and their continuations)."""
    start, parts, taking = None, [], not prompt
    for no, line in lines:
        stripped = line.strip()
        if start is None:
            if prompt:
                taking = stripped.startswith('$ ')
                stripped = stripped[2:] if taking else stripped
            if not taking or not stripped:
                continue
            start = no
        if stripped.endswith('\\'):
            parts.append(stripped[:-1])
            continue
        parts.append(stripped)
        yield start, ' '.join(p.strip() for p in parts)
        start, parts = None, []
    if start is not None:
        yield start, ' '.join(p.strip() for p in parts)


def fenced_commands(text: str) -> list[Command]:
    """Every command of the fenced blocks (module rules)."""
    out = []
    for label, lines, _, _ in fenced_blocks(text):
        if label == 'console':
            joined = list(joined_lines(lines, prompt=True))
        elif label in COMMAND_LANGS:
            joined = list(joined_lines(lines))
        elif label == '':
            joined = list(joined_lines(lines))
            if not joined or not looks_like_command(joined[0][1]):
                continue  # an output block
        else:
            continue
        for no, line in joined:
            out += commands_of_line(no, line)
    return out


def outside_fences(text: str) -> str:
    """``text`` with the fenced blocks' lines (fences included) blanked, lines kept."""
    lines = text.splitlines()
    for _, _, opened, closed in fenced_blocks(text):
        lines[opened - 1:closed] = [''] * (closed - opened + 1)
    return '\n'.join(lines)


def inline_commands(text: str) -> list[Command]:
    """Inline backtick spans that start with our executable, ``ros2 run`` of ours or make."""
    body = outside_fences(text)
    out = []
    for m in re.finditer(r'(?<!`)`([^`]+)`(?!`)', body):
        span = ' '.join(m.group(1).split())
        words, ok = split_words(span)
        if not ok or not words:
            continue
        name = program_name(words[0])
        if (name in OURS and len(words) > 1) or tuple(words[:3]) == ROS2_RUN or \
                (name == 'make' and len(words) > 1):
            line = body.count('\n', 0, m.start()) + 1
            out.append(Command(line, span, tuple(words), {}, True))
    return out


def readme_commands(path: Path = REPO / 'README.md') -> list[Command]:
    """Fenced and inline commands of the README, in the order of the file."""
    text = path.read_text()
    return sorted(fenced_commands(text) + inline_commands(text), key=lambda c: c.line)

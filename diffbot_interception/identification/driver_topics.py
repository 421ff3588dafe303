"""The driver's topic names, from a bag and through every step of record -> identify -> tune -> deploy.

A robot's driver rarely listens on ``/cmd_vel`` and publishes ``/odom`` under those very
names (``/husky/cmd_vel``, ``/diffbot_base_controller/odom``, a namespace).  bringup's
excitation records them under whatever names its ``--remap``/``--namespace`` give; identify
then finds them in the bag by type (:func:`find_topics`), and writes them into the params
file's header (:func:`remap_comment`), which ``diffbot tune`` carries into its own output and
into the deploy line it prints (:func:`read_remaps`, :func:`remap_flags`).  The names are
ROS arguments (remaps), not parameters: nothing here reaches a node but through bringup's
``--remap``.

Reference: issue 22 item 1 ("Names").
"""
from __future__ import annotations

import re
import shlex
from pathlib import Path

CMD_TYPES = ('geometry_msgs/msg/Twist', 'geometry_msgs/msg/TwistStamped')
ODOM_TYPE = 'nav_msgs/msg/Odometry'
DEFAULTS = {'cmd_vel': '/cmd_vel', 'odom': '/odom'}  # as our nodes name them, unremapped
COMMENT = 'driver topics:'  # the header line of a params file naming the driver's topics
_LINE = re.compile(r'^#\s*driver topics:\s*(.*)$')


class TopicChoiceError(ValueError):
    """The bag holds no topic, or several equally likely topics, of a needed type."""


def _pick(info, types, suffix, role, flag) -> str:
    """The one topic of ``types`` with messages; among several, the one ending in ``suffix``."""
    found = sorted(name for name, t in info.items()
                   if t.type in types and t.message_count > 0)
    if len(found) == 1:
        return found[0]
    if not found:
        have = ', '.join(f'{n} [{t.type}]' for n, t in sorted(info.items())) or 'none'
        raise TopicChoiceError(f'the bag holds no {role} topic ({" or ".join(types)}) with '
                               f'messages; topics: {have}')
    named = [n for n in found if n.rstrip('/').split('/')[-1] == suffix]
    if len(named) == 1:
        return named[0]
    listed = ', '.join(f'{n} [{info[n].type}, {info[n].message_count} messages]'
                       for n in (named or found))
    raise TopicChoiceError(f'the bag holds several {role} topics: {listed}; name the '
                           f'driver\'s with {flag} NAME')


def find_topics(info, cmd_topic=None, odom_topic=None) -> tuple[str, str]:
    """(command topic, odometry topic) of a bag's ``{topic: TopicInfo}``.

    A name given is kept as it is (the reader checks it).  Otherwise the topic of the type
    when the bag holds one of it (with messages); of several, the one whose last name
    element is ``cmd_vel`` / ``odom`` (our own bags also hold /reference, an Odometry, and
    /perturbation); else TopicChoiceError listing the candidates and the flag to pass.
    """
    cmd = cmd_topic or _pick(info, CMD_TYPES, 'cmd_vel', 'command', '--cmd-topic')
    odom = odom_topic or _pick(info, (ODOM_TYPE,), 'odom', 'odometry', '--odom-topic')
    return cmd, odom


def remap_flags(cmd_topic: str, odom_topic: str) -> str:
    """bringup's ``--remap`` flags (with a leading space) for the driver's names; '' when
    they are our nodes' own names."""
    flags = [f'--remap {ours}:={shlex.quote(name)}' for ours, name in
             (('cmd_vel', cmd_topic), ('odom', odom_topic)) if name != DEFAULTS[ours]]
    return ''.join(' ' + f for f in flags)


def remap_comment(cmd_topic: str, odom_topic: str) -> str:
    """The header line (without '# ') naming the driver's topics as bringup flags."""
    flags = remap_flags(cmd_topic, odom_topic).strip()
    return f'{COMMENT} {flags or "(our own names: /cmd_vel, /odom)"}'


def remap_comment_of(flags: str) -> str:
    """The header line (without '# ') of ``--remap`` flags as :func:`read_remaps` gives them."""
    return f'{COMMENT} {flags.strip()}'


def read_remaps(path) -> str:
    """The ``--remap`` flags (with a leading space) a params file's header names; ''."""
    if path is None:
        return ''
    try:
        lines = Path(path).read_text().splitlines()
    except (OSError, UnicodeDecodeError):
        return ''
    for line in lines:
        if not line.startswith('#'):
            break
        match = _LINE.match(line)
        if match:
            flags = match.group(1).strip()
            return '' if flags.startswith('(') else ' ' + flags
    return ''

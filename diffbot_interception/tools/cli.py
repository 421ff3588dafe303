"""``diffbot``: the offline command line (simulate, tune, reproduce, study, report,
bag-repair, identify).

Each subcommand lives in its own module exposing ``add_parser(subparsers)`` (which
sets ``func`` on its parser) and is listed in :data:`COMMANDS`.  Bad input exits with
code 2 and one line on stderr naming what was wrong, never a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from diffbot_interception.core.errors import UsageError
from diffbot_interception.core.params import ConfigError
from diffbot_interception.core.paths.timed import PathError

COMMANDS = tuple(f'diffbot_interception.tools.commands.{name}'
                 for name in ('simulate', 'tune', 'reproduce', 'study', 'report', 'repair',
                              'identify'))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='diffbot', description='Offline tools of diffbot_interception: simulate the '
        'paper scenario, tune gains by PSO, reproduce the paper, report on bags.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for name in COMMANDS:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ConfigError, PathError, UsageError, FileNotFoundError) as exc:
        print(f'diffbot {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'diffbot {args.command}: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())

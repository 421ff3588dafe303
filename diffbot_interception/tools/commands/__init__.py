"""The subcommands of ``diffbot``: each module has ``add_parser(subparsers)`` and its ``run``.

They parse arguments, call the library modules of :mod:`diffbot_interception.tools`
(and the core), print and write files; no computation of their own lives here.
"""

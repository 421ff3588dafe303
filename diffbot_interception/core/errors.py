"""The one error class of the command line: bad input, printed as one line, exit code 2."""


class UsageError(ValueError):
    """Bad command-line input; :func:`diffbot_interception.tools.cli.main` prints it as
    ``diffbot <command>: error: <message>`` and exits with code 2."""

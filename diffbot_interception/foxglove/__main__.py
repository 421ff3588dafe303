"""``python -m diffbot_interception.foxglove``: the live Foxglove bridge (see :mod:`.cli`)."""
import sys

from diffbot_interception.foxglove.cli import main

if __name__ == '__main__':  # importing the module (pkgutil.walk_packages) starts nothing
    sys.exit(main())

"""``python -m diffbot_interception.foxglove``: the live Foxglove bridge (see :mod:`.cli`)."""
import sys

from .cli import main

sys.exit(main())

"""``diffbot bag-repair BAG``: rebuild a finished MCAP and metadata.yaml after a kill."""
from __future__ import annotations

from ..errors import UsageError


def add_parser(sub) -> None:
    p = sub.add_parser('bag-repair', help='rebuild a bag whose recorder was killed',
                       description='Rebuild a finished MCAP file and metadata.yaml from a bag '
                       'whose recorder was killed: every complete chunk is kept; the '
                       'original file is kept beside it with the suffix .orig.')
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--compression', choices=('zstd', 'lz4', 'none'), default='zstd',
                   help='chunk compression of the rewritten file (default: %(default)s)')
    p.set_defaults(func=run)


def run(args) -> int:
    from ...bag.reader import BagError
    from ...bag.repair import repair_bag
    try:
        print(repair_bag(args.bag, args.compression))
    except (BagError, OSError) as exc:
        raise UsageError(str(exc)) from None
    return 0

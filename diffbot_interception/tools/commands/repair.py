"""``diffbot bag-repair BAG``: rebuild a finished MCAP and metadata.yaml after a kill."""
from __future__ import annotations

from diffbot_interception.core.errors import UsageError


def add_parser(sub) -> None:
    p = sub.add_parser('bag-repair', help='rebuild a bag whose recorder was killed',
                       description='Rebuild finished MCAP files and metadata.yaml of a bag '
                       'whose recorder was killed or ran out of disk (split bags too): every '
                       'complete chunk is kept; an original file is kept beside it with the '
                       'suffix .orig, or sealed in place when the disk has no room for a copy.')
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--compression', choices=('zstd', 'lz4', 'none'), default='zstd',
                   help='chunk compression of the rewritten file (default: %(default)s)')
    p.add_argument('--in-place', action='store_true',
                   help='seal cut files in place (truncate, add a footer) instead of rewriting '
                        'them; chosen anyway when the disk has no room for a copy')
    p.set_defaults(func=run)


def run(args) -> int:
    from diffbot_interception.bag.reader import BagError
    from diffbot_interception.bag.repair import repair_bag
    try:
        print(repair_bag(args.bag, args.compression, in_place=True if args.in_place else None))
    except (BagError, OSError) as exc:
        raise UsageError(str(exc)) from None
    return 0

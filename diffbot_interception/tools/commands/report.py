"""``diffbot report BAG``: metrics.json and Figures 6-9 from any bag with /odom and /reference."""
from __future__ import annotations

from pathlib import Path

from diffbot_interception.core.errors import UsageError
from diffbot_interception.core.params import default_config_path, load_config


def add_parser(sub) -> None:
    p = sub.add_parser('report', help='metrics and figures from a recorded bag',
                       description=__doc__)
    p.add_argument('bag', type=Path, help='bag directory (with metadata.yaml) or a .mcap file')
    p.add_argument('--config', type=Path, default=None,
                   help="params YAML of the run (default: the run directory's params.yaml, "
                        'else the paper scenario)')
    p.add_argument('--out', type=Path, default=None,
                   help='output directory (default: the bag\'s run directory)')
    p.add_argument('--no-figures', action='store_true', help='metrics only')
    p.set_defaults(func=run)


def run(args) -> int:
    from diffbot_interception.tools.bag_metrics import report_bag
    from diffbot_interception.tools.results import format_table
    bag = args.bag
    if not bag.exists():
        raise UsageError(f'no bag at {bag}')
    run_dir = bag.parent if bag.is_dir() else bag.parent.parent
    config = args.config
    if config is None and (run_dir / 'params.yaml').exists():
        config = run_dir / 'params.yaml'
    if config is None:
        config = default_config_path()
        print(f'diffbot report: no params.yaml beside the bag; using {config}')
    cfg = load_config(config)
    out = args.out or run_dir
    try:
        runs = report_bag(bag, cfg, out, figures=not args.no_figures)
    except ValueError as exc:
        raise UsageError(f'{bag}: {exc}') from None
    print(format_table(runs))
    for warning in runs[0].get('warnings', []):
        print(f'diffbot report: warning: {warning}')
    print(f'diffbot report: wrote {Path(out) / "metrics.json"}'
          + ('' if args.no_figures else f' and {Path(out) / "figures"}/'))
    return 0

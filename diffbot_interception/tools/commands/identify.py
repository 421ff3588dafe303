"""``diffbot identify BAG``: fit a robot's velocity loop from a bag; write its params file."""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

DESCRIPTION = """\
Fit the velocity loop of a robot's driver from any bag holding its commands (/cmd_vel,
geometry_msgs/Twist or TwistStamped) and its odometry (/odom, nav_msgs/Odometry; other
names are found by type): per channel (v, omega) a pure delay, a static gain, a velocity
saturation and a rate-limited first-order lag (time constant tau), plus the odometry's
rate and noise.  The structure (with or without gain and limits) is chosen on held-out
data (one second in three, fitted on the rest); a channel whose held-out R^2 is under 0.9
is refused (exit 2, the figure is still written).  Prints the fit (values, R^2 and
residual RMS per channel), writes a figure of measured against modelled response, and
writes a params YAML: the base config with plant.model velocity_lag and the fitted values,
scenario.dt_control at the odometry period, limits.* at the fitted saturations times
--margin, and ros.cmd_vel_stamped as the bag's /cmd_vel type.

Without --config the base is the robot profile config/real_robot.yaml and the scenario one
the robot can drive: a circle at half limits.v_max (radius at least 0.5 m, turn rate at
most half limits.w_max), starting at the robot (scenario.anchor robot), realtime, 12 s.
With --config its scenario is kept, with a warning if it asks more than the limits.
Next: `diffbot tune --config robot.yaml` tunes the gains for this plant at this rate
within these limits (identify prints the command, with bounds for interception + FOSMC).

Times: /cmd_vel uses its header stamps when it is TwistStamped with stamps set, else the
log time (the recorder's receive time); /odom its header stamps.  Both must be on one
clock.  Too little excitation (constant commands, no motion) is refused with exit code 2
and what to drive: `bringup --no-plant --excite` records a bag that passes."""

EPILOG = """\
examples:
  bringup --no-plant --excite --v-max 0.3 --w-max 1.0 --duration 60
  diffbot identify runs/<run>/bag --out robot.yaml
  diffbot tune --config robot.yaml --bounds g1=0:20 g2=0:20 T_h=0.05:1.5 --out tuned.yaml
  bringup --no-plant --config tuned.yaml
  diffbot identify teleop_bag --cmd-topic /diff_drive_controller/cmd_vel --cmd-timeout 0.5

exit codes: 0 fitted, 2 bad input, too little excitation, or a held-out R^2 under 0.9"""


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser('identify', help="fit a robot's velocity loop from a bag; writes a "
                       'params YAML', description=DESCRIPTION, epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('bag', type=Path, help='bag directory (with metadata.yaml) or a .mcap file')
    p.add_argument('--out', type=Path, default=Path('robot.yaml'), metavar='FILE',
                   help='params YAML to write (default: %(default)s)')
    p.add_argument('--figure', type=Path, default=None, metavar='PATH',
                   help='PNG of measured against modelled response (default: <out>_fit.png)')
    p.add_argument('--cmd-timeout', type=float, default=None, metavar='S',
                   help="the driver's command timeout [s]: a command older than this counts "
                        'as zero (default: every command holds until the next)')
    p.add_argument('--config', type=Path, default=None, metavar='FILE',
                   help='base params YAML whose scenario, controller and gains the output '
                        'keeps (default: config/real_robot.yaml with a circle at half the '
                        'fitted limits)')
    p.add_argument('--margin', type=float, default=0.9,
                   help='limits.* = margin x the fitted saturation, in (0, 1] (default: '
                        '%(default)s)')
    p.add_argument('--cmd-topic', default=None,
                   help='command topic (default: the bag\'s Twist/TwistStamped topic; of '
                        'several, the one named .../cmd_vel)')
    p.add_argument('--odom-topic', default=None,
                   help='odometry topic (default: the bag\'s Odometry topic; of several, the '
                        'one named .../odom)')
    p.set_defaults(func=run)
    return p


def _check_args(args) -> None:
    from diffbot_interception.core.errors import UsageError
    if not args.bag.exists():
        raise UsageError(f'no bag at {args.bag}')
    if not (math.isfinite(args.margin) and 0.0 < args.margin <= 1.0):
        raise UsageError(f'--margin {args.margin:g} is out of range; allowed (0, 1]')
    timeout = args.cmd_timeout
    if timeout is not None and not (math.isfinite(timeout) and 0.001 <= timeout <= 60.0):
        raise UsageError(f'--cmd-timeout {timeout:g} is out of range; allowed [0.001, 60] s')


def _fit(args):
    """(DriveRecord, Identification, wall time [s]); bad bags and refusals as UsageError."""
    from diffbot_interception.bag.reader import BagError
    from diffbot_interception.core.errors import UsageError
    from diffbot_interception.identification.bag_data import BagContentError, identify_record, read_drive_record
    from diffbot_interception.identification.sysid import InsufficientExcitation
    try:
        rec = read_drive_record(args.bag, args.cmd_topic, args.odom_topic)
    except (BagError, BagContentError) as exc:
        raise UsageError(f'{args.bag}: {exc}') from None
    start = time.perf_counter()
    try:
        ident = identify_record(rec, args.cmd_timeout)
    except InsufficientExcitation as exc:
        raise UsageError(f'{args.bag}: {exc}') from None
    return rec, ident, time.perf_counter() - start


def _header(args, rec, ident) -> list[str]:
    from diffbot_interception.identification.driver_topics import remap_comment
    v, w = ident.v, ident.w
    return [f'Identified by `diffbot identify {args.bag}` from {ident.t[-1] - ident.t[0]:.1f} s '
            f'of {rec.cmd_topic} and {rec.odom_topic}.',
            remap_comment(rec.cmd_topic, rec.odom_topic),
            f'v: tau {v.tau * 1e3:.1f} ms, delay {v.delay * 1e3:.1f} ms, R^2 {v.r2:.3f}; '
            f'omega: tau {w.tau * 1e3:.1f} ms, delay {w.delay * 1e3:.1f} ms, R^2 {w.r2:.3f}.',
            f'limits.* are {args.margin:g} x the fitted saturations (or the range driven).']


def run(args) -> int:
    """Entry of ``diffbot identify``; returns the exit code."""
    from diffbot_interception.core.params import default_config_path, load_config
    from diffbot_interception.identification.bag_data import REFUSE_HINT, poor_channels, summary_lines
    from diffbot_interception.identification.figure import write_identification_figure
    from diffbot_interception.identification.profile import (
        identified_params_file,
        limit_warnings,
        scenario_text,
        tune_command,
    )
    _check_args(args)
    base = load_config(args.config or default_config_path('real_robot.yaml'))
    rec, ident, seconds = _fit(args)
    for note in rec.notes:
        print(f'diffbot identify: note: {note}')
    print('\n'.join(summary_lines(rec, ident)))
    print(f'(fitted in {seconds:.1f} s)')
    for warning in ident.warnings:
        print(f'diffbot identify: warning: {warning}')
    figure = args.figure or args.out.with_name(args.out.stem + '_fit.png')
    write_identification_figure(ident, figure, title=str(args.bag))
    poor = poor_channels(ident)
    if poor:
        from diffbot_interception.core.errors import UsageError
        print(f'\nfigure: {figure}')
        raise UsageError(f'{args.bag}: {"; ".join(poor)}: {REFUSE_HINT}; no params file '
                         'written')
    overrides = {'ros.cmd_vel_stamped': rec.stamped}
    if args.cmd_timeout is not None:
        overrides['ros.cmd_vel_timeout'] = args.cmd_timeout
    out = identified_params_file(ident, base, args.out, margin=args.margin, overrides=overrides,
                                 scenario=args.config is None, header=_header(args, rec, ident))
    lim = out.cfg.limits
    print(f'\nfigure: {figure}')
    print(f'params: {out.path} (plant.model {out.cfg.plant.model}; scenario.dt_control '
          f'{out.cfg.scenario.dt_control:g} s; limits v {lim.v_max:.3g} m/s, omega '
          f'{lim.w_max:.3g} rad/s, a {lim.a_max:.3g} m/s^2, alpha {lim.alpha_max:.3g} rad/s^2; '
          f'cmd_vel {"TwistStamped" if rec.stamped else "Twist"})')
    print(f'scenario: {scenario_text(out.cfg)}'
          + ('' if args.config else ' (the default; --config FILE keeps your own)'))
    for warning in limit_warnings(out.cfg):
        print(f'diffbot identify: warning: {warning}')
    print(f'next: {tune_command(out.path, out.cfg)}')
    return 0

"""Read what ``diffbot identify`` needs from a bag, on one clock, and fit the velocity loop.

A bag (ours, rosbag2's or a bare ``.mcap``) gives the commands (/cmd_vel:
geometry_msgs/Twist or TwistStamped) and the odometry (/odom: nav_msgs/Odometry).  Each
topic's times are its header stamps when it has them, else the log time (the recorder's
receive time); a TwistStamped whose stamps are unset (0) counts as unstamped.  Both
topics must be on one clock: each topic's times are compared with the log times of the
same messages, and topics whose offsets differ by more than CLOCK_REFUSE (one stamped in
sim time, the other in wall time) are refused.  The fit itself is the core's
:func:`~diffbot_interception.identification.sysid.identify`.

Reference: issue 13 (``diffbot identify BAG``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from diffbot_interception.bag.reader import topic_info
from diffbot_interception.identification.driver_topics import CMD_TYPES, ODOM_TYPE, TopicChoiceError, find_topics
from diffbot_interception.identification.sysid import Identification, identify
from diffbot_interception.wire.bag_messages import iter_decoded
from diffbot_interception.wire.messages import pose_twist, stamp_ns, twist_of

HEADER, LOG = 'header stamps', "log time (the recorder's receive time)"
CLOCK_REFUSE = 1.0  # [s] offsets between the topics' clocks beyond this: not one clock
CLOCK_WARN = 0.05  # [s] ... beyond this: said, as it adds to (or takes from) the delay
R2_REFUSE = 0.9  # a channel whose held-out R^2 is below this is refused (exit 2)


class BagContentError(ValueError):
    """The bag lacks what identify needs, or its topics are not on one clock."""


@dataclass(frozen=True, eq=False)
class DriveRecord:
    """Commands and odometry of one bag, times in seconds since ``origin_ns``.

    Attributes
    ----------
    t_cmd, v_cmd, w_cmd : ndarray, shape (m,)
        Command times [s], v [m/s] and omega [rad/s].
    t_odom, x, y, theta, v_odom, w_odom : ndarray, shape (n,)
        Odometry times [s], pose [m, m, rad] and twist [m/s, rad/s] (body frame).
    origin_ns : int
        The first command's time [ns], on the clock of ``cmd_clock``.
    cmd_type : str
        'geometry_msgs/msg/Twist' or 'geometry_msgs/msg/TwistStamped'.
    cmd_clock, odom_clock : str
        HEADER or LOG: where each topic's times came from.
    clock_gap : float
        Median (odom time - log time) minus median (command time - log time) [s].
    notes : tuple of str
        What was noticed while reading (unset stamps, dropped samples, clock offset).
    cmd_topic, odom_topic : str
        The topics read (given, or found by type: :func:`.driver_topics.find_topics`).
    """

    t_cmd: np.ndarray
    v_cmd: np.ndarray
    w_cmd: np.ndarray
    t_odom: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v_odom: np.ndarray
    w_odom: np.ndarray
    origin_ns: int
    cmd_type: str
    cmd_clock: str
    odom_clock: str
    clock_gap: float
    notes: tuple
    cmd_topic: str = '/cmd_vel'
    odom_topic: str = '/odom'

    @property
    def stamped(self) -> bool:
        """Whether the commands are TwistStamped (what the robot's driver subscribes to)."""
        return self.cmd_type.endswith('TwistStamped')


def _topic_type(info, topic, allowed, flag) -> str:
    if topic not in info:
        have = ', '.join(sorted(info)) or 'none'
        raise BagContentError(f'the bag has no {topic} topic (topics: {have}); name the right '
                              f'one with {flag}')
    kind = info[topic].type
    if kind not in allowed:
        raise BagContentError(f'{topic} is {kind}; identify needs {" or ".join(allowed)}')
    if info[topic].message_count == 0:
        raise BagContentError(f'{topic} holds no message: was it recorded while the robot '
                              'drove?')
    return kind


def _read(bag, cmd_topic, odom_topic):
    """Per topic: (header stamps [ns] or None per message, log times [ns], values)."""
    rows = {cmd_topic: ([], [], []), odom_topic: ([], [], [])}
    for topic, msg, log_ns, _ in iter_decoded(bag, (cmd_topic, odom_topic)):
        header = getattr(msg, 'header', None)
        stamps, logs, values = rows[topic]
        stamps.append(stamp_ns(header.stamp) if header is not None else 0)
        logs.append(log_ns)
        values.append(pose_twist(msg) if topic == odom_topic else twist_of(msg))
    return {t: (np.array(s, dtype=np.int64), np.array(g, dtype=np.int64),
                np.array(v, dtype=np.float64).reshape(len(v), -1)) for t, (s, g, v) in rows.items()}


def _times(stamps, logs, stamped, topic, notes):
    """(times [ns], clock) of one topic: its header stamps if all are set, else log time."""
    if not stamped:
        return logs, LOG
    unset = int(np.count_nonzero(stamps == 0))
    if unset == 0:
        return stamps, HEADER
    notes.append(f'{topic}: {unset} of {stamps.size} header stamps are unset (0): its times '
                 'are the log time')
    return logs, LOG


def _finite(topic, times, logs, values, notes):
    keep = np.all(np.isfinite(values), axis=1)
    if not keep.all():
        notes.append(f'{topic}: dropped {np.count_nonzero(~keep)} messages with non-finite '
                     'values')
    return times[keep], logs[keep], values[keep]


def _clock_gap(cmd, odom, cmd_topic, odom_topic, notes) -> float:
    """Offset [s] between the topics' clocks, measured against the log time; refuse > CLOCK_REFUSE."""
    (tc, lc, clock_c), (to, lo, clock_o) = cmd, odom
    gap = float(np.median(to - lo) - np.median(tc - lc)) * 1e-9
    if abs(gap) > CLOCK_REFUSE:
        raise BagContentError(
            f'{cmd_topic} ({clock_c}) and {odom_topic} ({clock_o}) are not on one clock: '
            f'against the log time they are {gap:+.6g} s apart (one stamped in sim time, the '
            'other in wall time?); record with every node on the same clock (use_sim_time '
            'alike)')
    if abs(gap) > CLOCK_WARN:
        notes.append(f'{odom_topic} times are {gap * 1e3:+.0f} ms off {cmd_topic} times against '
                     'the log time: if the robot\'s clock is off by that much, the fitted delay '
                     'is off by it too')
    return gap


def read_drive_record(bag, cmd_topic: str | None = None, odom_topic: str | None = None) -> DriveRecord:
    """Commands and odometry of a bag, on one clock.

    ``cmd_topic`` / ``odom_topic`` None: found by type (:func:`.driver_topics.find_topics`).

    Raises
    ------
    BagContentError
        A topic missing, of the wrong type or empty, or several candidates; the two
        topics on different clocks.
    BagError
        The path is not a readable bag.
    """
    info = topic_info(bag)
    given = (cmd_topic, odom_topic)
    try:
        cmd_topic, odom_topic = find_topics(info, cmd_topic, odom_topic)
    except TopicChoiceError as exc:
        raise BagContentError(str(exc)) from None
    found = [f'{name} ({what})' for name, what, flag in
             ((cmd_topic, 'commands', given[0]), (odom_topic, 'odometry', given[1]))
             if flag is None]
    cmd_type = _topic_type(info, cmd_topic, CMD_TYPES, '--cmd-topic')
    _topic_type(info, odom_topic, (ODOM_TYPE,), '--odom-topic')
    rows = _read(bag, cmd_topic, odom_topic)
    notes = [f'found by type: {", ".join(found)}; --cmd-topic/--odom-topic choose others'] \
        if found and (cmd_topic, odom_topic) != ('/cmd_vel', '/odom') else []
    streams = {}
    for topic, stamped in ((cmd_topic, cmd_type.endswith('TwistStamped')), (odom_topic, True)):
        stamps, logs, values = rows[topic]
        times, clock = _times(stamps, logs, stamped, topic, notes)
        times, logs, values = _finite(topic, times, logs, values, notes)
        if times.size == 0:
            raise BagContentError(f'{topic} holds no finite message')
        streams[topic] = (times, logs, clock, values)
    (tc, lc, clock_c, cmd), (to, lo, clock_o, odom) = streams[cmd_topic], streams[odom_topic]
    gap = _clock_gap((tc, lc, clock_c), (to, lo, clock_o), cmd_topic, odom_topic, notes)
    origin = int(tc.min())
    return DriveRecord(t_cmd=(tc - origin) * 1e-9, v_cmd=cmd[:, 0], w_cmd=cmd[:, 1],
                     t_odom=(to - origin) * 1e-9, x=odom[:, 0], y=odom[:, 1], theta=odom[:, 2],
                     v_odom=odom[:, 3], w_odom=odom[:, 4], origin_ns=origin, cmd_type=cmd_type,
                     cmd_clock=clock_c, odom_clock=clock_o, clock_gap=gap, notes=tuple(notes),
                     cmd_topic=cmd_topic, odom_topic=odom_topic)


def identify_record(rec: DriveRecord, cmd_timeout=None) -> Identification:
    """The core's :func:`~diffbot_interception.identification.sysid.identify` on a DriveRecord.

    Raises InsufficientExcitation (the message says what to drive).
    """
    return identify(rec.t_cmd, rec.v_cmd, rec.w_cmd, rec.t_odom, rec.x, rec.y, rec.theta,
                    rec.v_odom, rec.w_odom, cmd_timeout=cmd_timeout)


def _limit(value, unit) -> str:
    return 'not seen' if math.isnan(value) else f'{value:.4g} {unit}'


def summary_lines(rec: DriveRecord, ident: Identification, cmd_topic=None,
                  odom_topic=None) -> list[str]:
    """The printed fit: sources and clocks, the odometry as a sensor, one row per channel."""
    cmd_topic, odom_topic = cmd_topic or rec.cmd_topic, odom_topic or rec.odom_topic
    odo = ident.odometry
    span = float(ident.t[-1] - ident.t[0])
    lines = [f'{cmd_topic}: {rec.t_cmd.size} messages [{rec.cmd_type}], times from the '
             f'{rec.cmd_clock}',
             f'{odom_topic}: {rec.t_odom.size} messages [{ODOM_TYPE}], times from the '
             f'{rec.odom_clock}',
             f'one clock: the two differ by {rec.clock_gap * 1e3:+.1f} ms against the log time; '
             f'fitted {span:.1f} s of commands',
             f'odometry: {odo.rate:.4g} Hz (jitter {odo.jitter * 1e3:.2g} ms, longest gap '
             f'{odo.max_gap * 1e3:.3g} ms), noise x {odo.noise_x * 1e3:.3g} mm, y '
             f'{odo.noise_y * 1e3:.3g} mm, theta {odo.noise_theta * 1e3:.3g} mrad; velocities '
             f'from the {"/".join(ident.velocity_source)} (v/omega)',
             '',
             f'{"channel":<8}{"tau [ms]":>10}{"delay [ms]":>12}{"gain":>8}{"saturation":>16}'
             f'{"rate limit":>18}{"held-out R^2":>14}{"R^2":>8}{"residual RMS":>16}']
    for name, fit, unit, rate_unit in (('v', ident.v, 'm/s', 'm/s^2'),
                                       ('omega', ident.w, 'rad/s', 'rad/s^2')):
        lines.append(f'{name:<8}{fit.tau * 1e3:>10.1f}{fit.delay * 1e3:>12.1f}{fit.k:>8.3f}'
                     f'{_limit(fit.u_max, unit):>16}{_limit(fit.a_max, rate_unit):>18}'
                     f'{fit.r2_holdout:>14.3f}{fit.r2:>8.3f}{f"{fit.rms:.3g} {unit}":>16}')
    lines.append('(gain: achieved per commanded; saturation and rate limit: achieved values)')
    for name, fit in (('v', ident.v), ('omega', ident.w)):
        lines.append(f'model {name}: {fit.reason}')
    if ident.skid is not None:
        lines.append(f'model v and omega: {ident.skid.reason}')
    return lines


def poor_channels(ident: Identification, least: float = R2_REFUSE) -> list[str]:
    """One line per channel whose held-out R^2 is below ``least``, saying what to try."""
    out = []
    for name, fit in (('v', ident.v), ('omega', ident.w)):
        if not fit.r2_holdout >= least:  # NaN too
            out.append(f'{name}: held-out R^2 {fit.r2_holdout:.3f} < {least:g}')
    return out


REFUSE_HINT = ('the model does not predict this robot: try a longer excitation '
               '(--duration 60) within what the robot can do (--v-max/--w-max), --cmd-timeout '
               'if the driver stops on a command timeout, check that the command and odometry '
               'topics are the same robot\'s (--cmd-topic/--odom-topic), and look at the figure')

"""/diagnostics (diagnostic_msgs/DiagnosticArray) of every node: one status a second.

The shared part of every node's diagnostics: event counters, input and output rates,
the status (OK / WARN / ERROR, a message, key values) and its publication at 1 Hz on a
steady-clock timer, which runs in lockstep too, where sim time may stand still.  Each
node only counts its own events and says what they mean (its ``diagnose``).

Status name: the node's name (with its namespace, if any: ``robot1/controller``).
A change of level is logged as ``diagnostics: LEVEL: message``, which bringup's progress
line reads (:mod:`diffbot_interception.launch.status_log`).
"""
from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

OK, WARN, ERROR = 0, 1, 2
#: standing and no /reference: the reference node is idle (no plan), so these inputs' silence
#: is expected, not a fault (README "Standing controller")
IDLE_INPUTS = ('/reference in', '/tracking_error in')
LEVEL_NAMES = ('OK', 'WARN', 'ERROR')
TOPIC = '/diagnostics'
PERIOD = 1.0  # [s]
QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


def status_name(node) -> str:
    """``controller``, or ``robot1/controller`` in namespace /robot1."""
    return node.get_fully_qualified_name().lstrip('/')


class Diagnostics:
    """Counters and the 1 Hz status of one node.

    Parameters
    ----------
    node : rclpy.node.Node
        Publishes the status and logs level changes.
    diagnose : callable
        ``diagnose(d) -> (checks, values)``: ``checks`` a list of ``(level, text)`` of what
        is wrong in the last period (empty: OK), ``values`` ``{key: value}`` to report; it
        reads ``d.total(key)``, ``d.delta(key)`` and ``d.rate(key)``.
    published : dict, optional
        ``{topic: messages sent}`` kept by the node's publishers (output rates).
    """

    def __init__(self, node, diagnose, published=None, period=PERIOD):
        self.node, self.diagnose = node, diagnose
        self.published = {} if published is None else published
        self.counts: dict[str, int] = {}
        self.inputs: list[str] = []
        self._before: dict[str, int] = {}
        self._t = time.monotonic()
        self.elapsed = period
        self.level = None
        self.ticks = 0  # statuses published
        self.standing = False  # a standing graph: a silent /reference is idle (IDLE_INPUTS)
        #: realtime: scenario t = 0 [ns, the node's clock]; before it a silent /reference is
        #: the start-up delay, not a fault (None: no start ahead, lockstep or already begun)
        self.start_ns = None
        self.pub = node.create_publisher(DiagnosticArray, TOPIC, QOS)
        node.create_timer(period, self.tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def count(self, key: str, n: int = 1) -> None:
        """Add ``n`` events of kind ``key``."""
        self.counts[key] = self.counts.get(key, 0) + n

    def set(self, key: str, total: int) -> None:
        """Set the running total of ``key``, for counters kept elsewhere."""
        self.counts[key] = total

    def counted(self, topic: str, callback):
        """``callback`` wrapped to count each message of input ``topic`` (its rate is reported)."""
        key = f'/{topic.lstrip("/")} in'
        self.inputs.append(key)
        self.counts.setdefault(key, 0)
        counts = self.counts

        def wrapper(msg):
            counts[key] += 1
            callback(msg)
        return wrapper

    def total(self, key: str) -> int:
        """Events of ``key`` since the start (inputs: ``'/odom in'``; outputs: ``'/odom'``)."""
        if key in self.counts:
            return self.counts[key]
        return self.published.get(key.lstrip('/'), 0)

    def delta(self, key: str) -> int:
        """Events of ``key`` in the last period."""
        return self.total(key) - self._before.get(key, 0)

    def rate(self, key: str) -> float:
        """Events of ``key`` per second in the last period [1/s]."""
        return self.delta(key) / self.elapsed if self.elapsed > 0 else 0.0

    def waiting(self) -> bool:
        """True before a realtime scenario's t = 0 (bringup's start-up delay)."""
        if self.start_ns is None:
            return False
        if self.node.get_clock().now().nanoseconds < self.start_ns:
            return True
        self.start_ns = None  # begun: from now on a silent input is a fault again
        return False

    def status(self) -> DiagnosticStatus:
        """This period's status: the node's checks, the missing inputs, rates and values."""
        checks, values = self.diagnose(self)
        silent = [k for k in self.inputs if self.delta(k) == 0]
        if self.standing and IDLE_INPUTS[0] in silent:  # no plan: idle, not a fault
            silent = [k for k in silent if k not in IDLE_INPUTS]
            checks = list(checks) + [(OK, 'idle (standing: no plan, no /reference)')]
        elif self.waiting():  # the reference starts at t = 0
            wait = 1e-9 * (self.start_ns - self.node.get_clock().now().nanoseconds)
            # the first period of a node is discovery's too: an input not matched yet is
            # not a fault (the driver's /odom took 1-2 s to arrive on a deploy)
            silent = [k for k in silent if k not in IDLE_INPUTS and self.ticks > 0]
            checks = list(checks) + [(OK, f'waiting for the start (t = 0 in {max(wait, 0.0):.1f} s)')]
        checks = list(checks) + [(WARN, f'no {k[:-3]} for {self.elapsed:.1f} s') for k in silent]
        level = max((lv for lv, _ in checks), default=OK)
        st = DiagnosticStatus(name=status_name(self.node), hardware_id=self.node.get_name())
        st.level = bytes([level])
        st.message = '; '.join(text for lv, text in checks if lv == level) or 'OK'
        rates = {f'{k} [Hz]': f'{self.rate(k):.1f}' for k in self.inputs}
        rates.update({f'/{t.lstrip("/")} out [Hz]': f'{self.rate(t):.1f}'
                      for t in sorted(self.published)})
        rates.update({k: _text(v) for k, v in values.items()})
        st.values = [KeyValue(key=k, value=v) for k, v in rates.items()]
        return st

    def tick(self) -> None:
        """Publish the status of the period just ended; log a change of level."""
        now = time.monotonic()
        self.elapsed = now - self._t
        st = self.status()
        msg = DiagnosticArray(status=[st])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(msg)
        level = st.level[0]
        if level != self.level:
            self.level = level
            text, logger = f'diagnostics: {LEVEL_NAMES[level]}: {st.message}', self.node.get_logger()
            if level == OK:  # one call site per severity (rclpy's rule)
                logger.info(text)
            elif level == WARN:
                logger.warning(text)
            else:
                logger.error(text)
        self._t = now
        self._before = {k: self.total(k) for k in list(self.counts) + list(self.published)}
        self.ticks += 1


def _text(value) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)

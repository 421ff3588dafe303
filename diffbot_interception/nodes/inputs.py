"""How a node hears its timed inputs: lockstep pairing, realtime gating, their QoS.

- :class:`InputPolicy`: the one owner of both ways a node takes its two timed inputs
  (the controller: tracking error and reference; the error transform: odometry and
  reference).  In lockstep it pairs them by stamp (:class:`StampPairs`) and hands each
  complete pair on; in realtime it keeps the latest accepted input of each kind
  (:class:`InputGate`) and hands them on when the triggering kind arrives and every
  input is fresh.  Its :class:`InputClock` is injectable: the node's ROS clock (sim time
  with ``use_sim_time``) for stamps, a steady clock for ages (the ROS clock too with
  ``use_sim_time`` in realtime: an outside simulator's /clock, :meth:`InputClock.of`).
- :class:`InputGate`: the latest accepted input of one kind. Refused: non-finite
  values, a stamp further ahead of the node's clock than ``ros.stamp_tolerance``
  (refused alone: the in-order inputs after it still pass), a stamp older than the
  latest accepted one.  Ages run on a steady clock from arrival, so a step of the
  system clock neither trips nor disables a watchdog.
- :func:`input_qos`: realtime subscriptions are best effort, which matches reliable
  and best-effort publishers alike (simulators' diff-drive plugins and many drivers
  publish odometry best effort); lockstep keeps reliable (our plant: every step counts).
  Either is overridable with rclpy's standard ``qos_overrides.<topic>.subscription.*``
  parameters (:func:`qos_overrides`).
"""
from __future__ import annotations

import math
import time

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions

from diffbot_interception.core.timebase import ns
from diffbot_interception.nodes.topics import DATA_QOS, WARN_PERIOD

SENSOR_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT,
                        history=HistoryPolicy.KEEP_LAST)


def input_qos(lockstep: bool) -> QoSProfile:
    """QoS of a subscription to /odom, /reference or /tracking_error in this mode."""
    return DATA_QOS if lockstep else SENSOR_QOS


def qos_overrides() -> QoSOverridingOptions:
    """Declare ``qos_overrides.<topic>.<publisher|subscription>.{depth,history,reliability}``."""
    return QoSOverridingOptions.with_default_policies()


class InputClock:
    """The clocks inputs are judged by: ``now_ns()`` the node's ROS time [ns] (sim time
    with ``use_sim_time``) for stamps, ``monotonic()`` a steady clock [s] for ages.  Tests
    and other time sources (a warped reference time) pass their own functions."""

    def __init__(self, node=None, now_ns=None, monotonic=time.monotonic):
        self.now_ns = now_ns or (lambda: node.get_clock().now().nanoseconds)
        self.monotonic = monotonic

    @classmethod
    def of(cls, node) -> 'InputClock':
        """The clocks of ``node``: with ``use_sim_time`` (an outside simulator's /clock,
        realtime mode) ages run on the ROS clock too, so the watchdogs follow /clock at
        any rate; else a steady clock."""
        if not uses_sim_time(node):
            return cls(node)
        return cls(node, monotonic=lambda: node.get_clock().now().nanoseconds * 1e-9)


def uses_sim_time(node) -> bool:
    """True if ``node`` runs on /clock (its ``use_sim_time`` parameter) in realtime mode."""
    return (node.cfg.ros.mode == 'realtime' and node.has_parameter('use_sim_time')
            and bool(node.get_parameter('use_sim_time').value))


def future_dated(node, t_ns: int, clock: InputClock | None = None) -> bool:
    """True if stamp ``t_ns`` [ns] lies more than ros.stamp_tolerance ahead of the node clock."""
    now = node.get_clock().now().nanoseconds if clock is None else clock.now_ns()
    return t_ns > now + ns(node.cfg.ros.stamp_tolerance)


class InputGate:
    """The latest accepted input of ``kind`` for ``node`` (see the module docstring).

    ``order``: 'not_older' refuses (and warns about) a stamp older than the latest;
    'newer' keeps only a newer stamp and ignores the others silently; ``finite``: refuse
    non-finite values (a node that checks them itself, with its own count, says False);
    ``future_warning``: the warning of a future-dated input (default: the gate's own).
    """

    def __init__(self, kind: str, node, clock: InputClock | None = None, *, order='not_older',
                 finite=True, future_warning=None):
        self.kind, self.node = kind, node
        self.clock = clock or InputClock.of(node)
        self.order, self.finite, self.future_warning = order, finite, future_warning
        self.log = node.get_logger().get_child(kind)  # a throttle budget of its own
        self.stamp_ns = self.arrived = self.values = None
        self.rejected = 0

    def _refuse(self, why: str) -> bool:
        self.rejected += 1
        self.log.warn(f'{why} /{self.kind} ignored', throttle_duration_sec=WARN_PERIOD)
        return False

    def offer(self, t_ns: int, values) -> bool:
        """Keep (stamp [ns], values) as the latest input if acceptable; True if kept."""
        if self.finite and not all_finite(*values):
            return self._refuse('non-finite')
        if future_dated(self.node, t_ns, self.clock):
            if self.future_warning is None:
                return self._refuse('future-dated (beyond ros.stamp_tolerance)')
            self.rejected += 1
            self.node.get_logger().warn(self.future_warning, throttle_duration_sec=WARN_PERIOD)
            return False
        if self.stamp_ns is not None:
            if self.order == 'newer' and t_ns <= self.stamp_ns:
                return False
            if self.order == 'not_older' and t_ns < self.stamp_ns:
                return self._refuse('out-of-order (stamp went back)')
        self.stamp_ns, self.arrived, self.values = t_ns, self.clock.monotonic(), values
        return True

    def age(self) -> float:
        """Seconds [s] since the latest accepted input arrived (steady clock); inf if none."""
        return math.inf if self.arrived is None else self.clock.monotonic() - self.arrived


#: what :meth:`InputPolicy.offer` did with an input in realtime
KEPT, REFUSED, STALE, SAMPLE = 'kept', 'refused', 'stale', 'sample'


class InputPolicy:
    """The one owner of lockstep pairing and realtime gating (see the module docstring).

    Parameters
    ----------
    node : ConfiguredNode
        Its ``cfg.ros`` gives the mode, ``input_timeout`` and ``stamp_tolerance``.
    kinds : tuple of str
        The two inputs in pairing order; samples hand their values in this order.  One
        input (a path follower's /odom): lockstep hands each on as it comes.
    trigger : str
        realtime: the kind whose arrival makes a sample (the other is its latest).
    on_sample : callable
        ``on_sample(t_ns, values)``: a complete sample of stamp ``t_ns`` [ns], ``values``
        one per kind (lockstep: both of that stamp; realtime: the latest of each).
    gates : dict, optional
        realtime: an :class:`InputGate` per kind (default: the standard gate).
    clock : InputClock, optional
        The clocks of the gates (default: the node's ROS clock and a steady clock).
    """

    def __init__(self, node, kinds, trigger, on_sample, gates=None, clock=None):
        self.node, self.kinds, self.trigger, self.on_sample = node, tuple(kinds), trigger, on_sample
        self.lockstep = node.cfg.ros.mode == 'lockstep'
        self.clock = clock or InputClock.of(node)
        self.pairs = StampPairs()
        self.gates = dict(gates or {k: InputGate(k, node, self.clock) for k in self.kinds})

    def offer(self, kind: str, t_ns: int, values) -> str | None:
        """Take one input.  lockstep: a sample once both of a stamp are in (returns None);
        realtime: KEPT, REFUSED, STALE (the trigger came while another input is older
        than ros.input_timeout: no sample) or SAMPLE."""
        if self.lockstep and len(self.kinds) == 1:  # one input (a path follower's /odom)
            self.on_sample(t_ns, (values,))
            return None
        if self.lockstep:
            pair = self.pairs.offer(self.kinds.index(kind), t_ns, values)
            if pair is not None:
                self.on_sample(t_ns, pair)
            return None
        if not self.gates[kind].offer(t_ns, values):
            return REFUSED
        if kind != self.trigger:
            return KEPT
        if not self.fresh():
            return STALE
        self.on_sample(t_ns, tuple(self.gates[k].values for k in self.kinds))
        return SAMPLE

    def fresh(self) -> bool:
        """realtime: every input present and younger than ros.input_timeout (steady clock)."""
        return max(g.age() for g in self.gates.values()) <= self.node.cfg.ros.input_timeout

    def clear(self) -> None:
        """Forget every input held (a managed node's cleanup, :mod:`.managed`)."""
        self.pairs = StampPairs()
        for gate in self.gates.values():
            gate.stamp_ns = gate.arrived = gate.values = None

    def latest(self, kind: str):
        """realtime: the latest accepted values of ``kind`` (None before any)."""
        return self.gates[kind].values

    @property
    def rejected(self) -> int:
        """Inputs the gates refused (realtime)."""
        return sum(g.rejected for g in self.gates.values())


def all_finite(*values) -> bool:
    return all(math.isfinite(v) for v in values)


class StampPairs:
    """lockstep: pairs two inputs (side 0 and side 1) that carry the same stamp.

    ``offer`` returns ``(value_0, value_1)`` once both sides of a stamp are in, else
    None; at most ``pending`` unmatched stamps are kept per side (oldest dropped).
    """

    def __init__(self, pending: int = 50):
        self.sides, self.pending = ({}, {}), pending

    def offer(self, side: int, t_ns: int, value):
        other = self.sides[1 - side]
        if t_ns in other:
            match = other.pop(t_ns)
            return (value, match) if side == 0 else (match, value)
        mine = self.sides[side]
        mine[t_ns] = value
        while len(mine) > self.pending:
            mine.pop(next(iter(mine)))
        return None

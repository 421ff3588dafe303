"""What the realtime nodes accept as input, how old it is, and the QoS that hears it.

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


def future_dated(node, t_ns: int) -> bool:
    """True if stamp ``t_ns`` [ns] lies more than ros.stamp_tolerance ahead of the node clock."""
    return t_ns > node.get_clock().now().nanoseconds + ns(node.cfg.ros.stamp_tolerance)


class InputGate:
    """The latest accepted input of ``kind`` for ``node`` (see the module docstring)."""

    def __init__(self, kind: str, node):
        self.kind, self.node = kind, node
        self.log = node.get_logger().get_child(kind)  # a throttle budget of its own
        self.stamp_ns = self.arrived = self.values = None
        self.rejected = 0

    def _refuse(self, why: str) -> bool:
        self.rejected += 1
        self.log.warn(f'{why} /{self.kind} ignored', throttle_duration_sec=WARN_PERIOD)
        return False

    def offer(self, t_ns: int, values) -> bool:
        """Keep (stamp [ns], values) as the latest input if acceptable; True if kept."""
        if not all_finite(*values):
            return self._refuse('non-finite')
        if future_dated(self.node, t_ns):
            return self._refuse('future-dated (beyond ros.stamp_tolerance)')
        if self.stamp_ns is not None and t_ns < self.stamp_ns:
            return self._refuse('out-of-order (stamp went back)')
        self.stamp_ns, self.arrived, self.values = t_ns, time.monotonic(), values
        return True

    def age(self) -> float:
        """Seconds [s] since the latest accepted input arrived (steady clock); inf if none."""
        return math.inf if self.arrived is None else time.monotonic() - self.arrived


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

"""What the nodes' topics share: QoS profiles, the warning period, a counting publisher.

- :data:`DATA_QOS`: every data topic (reliable, keep last 100); :data:`LATCHED_QOS`: the
  latched ones (/reference_path, /reference_plan).
- :class:`CountingPublisher`: counts what it sends (logged at shutdown, read by the soak
  and /diagnostics) and keeps its latest stamp (bringup's stall watch reads it).
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from diffbot_interception.core.timebase import NS_PER_S

#: rclpy's QoSOverridingOptions declare these (``qos_overrides./odom.subscription.depth``...)
QOS_OVERRIDES = 'qos_overrides.'

#: one warning of a kind at most this often [s] (rclpy's throttle: one budget per call site)
WARN_PERIOD = 2.0

DATA_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: environment variable: 'rclpy' makes the nodes' subscriptions deserialize with rclpy (A/B runs)
DECODE_VAR = 'DIFFBOT_DECODE'


class CountingPublisher:
    """Wraps an rclpy publisher; ``counts[topic]`` is the number of messages sent,
    ``stamps[topic]`` the latest stamp [ns] (the header's, or ``stamp_ns`` for a message
    without one)."""

    def __init__(self, pub, topic, counts, stamps=None):
        self.pub, self.topic, self.counts = pub, topic, counts
        self.stamps = {} if stamps is None else stamps
        counts.setdefault(topic, 0)

    def publish(self, msg, stamp_ns: int | None = None) -> None:
        self.pub.publish(msg)
        self.counts[self.topic] += 1
        header = getattr(msg, 'header', None)
        if header is not None:
            stamp_ns = header.stamp.sec * NS_PER_S + header.stamp.nanosec
        if stamp_ns is not None:
            self.stamps[self.topic] = stamp_ns

    def get_subscription_count(self) -> int:
        return self.pub.get_subscription_count()

"""The reference node's paths: the plans it hears on ``path.topic``, the messages it latches.

- :class:`PlannerPaths`: a nav_msgs/Path on ``path.topic``, latched or not.  The topic is
  subscribed to with the durability each publisher offers, looked at every DISCOVERY_PERIOD
  (steady clock): a latched path (transient local, as a late joiner needs) and a volatile one
  (Nav2's planner) are both heard, and no publisher sees a request it cannot serve.  A message
  heard on both subscriptions is passed on once (read from its CDR bytes,
  :mod:`..wire.path_cdr`, not as rclpy's objects); one whose frame_id is not ``ros.odom_frame``
  is refused with a warning (no tf2 here).
- :func:`path_message`, with :func:`..wire.messages.plan_bytes`: ``/reference_plan`` (the packed trajectory and
  the stamp of its t = 0, see messages.fill_plan) and ``/reference_path`` (the reference's
  path, each pose stamped with when the reference passes it).
"""
from __future__ import annotations

from nav_msgs.msg import Path
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from diffbot_interception.core.reference import path_samples
from diffbot_interception.core.timebase import ns
from diffbot_interception.wire import path_cdr

DISCOVERY_PERIOD = 0.5  #: [s] (steady clock) how often path.topic's publishers are looked at
PATH_DURABILITY = (DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE)


class PlannerPaths:
    """The paths of ``node.cfg.path.topic`` (see the module docstring); ``on_path(points)``
    gets the waypoints (n, 2) [m] of each new one in ``ros.odom_frame``."""

    def __init__(self, node, on_path):
        self.node, self.on_path = node, on_path
        self.topic, self.frame = node.cfg.path.topic, node.cfg.ros.odom_frame
        self.subs = {}  # durability: subscription, as the planner's publishers offer
        self.last = None  # (stamp, frame, hash of the points) of the latest path heard
        self.match()
        node.create_timer(DISCOVERY_PERIOD, self.match, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def match(self) -> None:
        """Subscribe with the durability of each publisher not matched yet."""
        for info in self.node.get_publishers_info_by_topic(self.topic):
            durability = info.qos_profile.durability
            if durability in self.subs or durability not in PATH_DURABILITY:
                continue
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=durability)
            self.subs[durability] = self.node.create_subscription(Path, self.topic, self._on_path,
                                                                  qos, raw=True)

    def _on_path(self, data: bytes) -> None:
        msg = path_cdr.decode(data)   # not rclpy's objects: 100,000 poses take seconds
        frame, odom_frame, points = msg.frame_id, self.frame, msg.points
        key = (msg.stamp_ns, frame, hash(points.tobytes()))
        if key == self.last:
            return  # the same message on the other subscription
        self.last = key
        if frame != odom_frame:
            self.node.get_logger().warn(f'path refused: its frame_id {frame!r} is not ros.odom_frame '
                                        f'{odom_frame!r} (no tf2 here: publish it in {odom_frame!r})')
            return
        self.on_path(points)


def path_message(ref, duration: float, epoch_ns: int, frame: str) -> bytes:
    """``/reference_path`` (CDR bytes, :func:`..wire.path_cdr.path_bytes`): the path of
    ``ref`` over ``duration`` [s] in ``frame``, each pose stamped with when the reference
    passes it (t = 0 at ``epoch_ns`` [ns])."""
    t, xy, theta = path_samples(ref, duration)
    return path_cdr.path_bytes([epoch_ns + ns(tk) for tk in t], xy, theta, frame, epoch_ns)

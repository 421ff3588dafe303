"""follow_path_node's paths in ``map``: into ``odom`` by tf2, or by a localization pose, or refused.

README "With Nav2", "Paths in map" (issue 21 item 9).  A goal whose path is in
``navigation.global_frame`` (``map``) is moved into ``ros.odom_frame`` before it is checked and
forwarded:

1. tf2 (``tf2_ros`` imports: a ROS install): the latest odom <- map transform of /tf;
2. else the latest localization pose on ``navigation.localization_topic`` (``amcl_pose``,
   geometry_msgs/PoseWithCovarianceStamped, transient local as AMCL offers it) combined with
   the odometry at its stamp (core.map_odom), if not older than
   ``navigation.localization_max_age`` (0: any age; AMCL publishes only when it updates);
3. else the goal is refused with INVALID_PATH naming both remedies.
"""
from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry

from diffbot_interception.core.map_odom import LocalizationFix, transform_points
from diffbot_interception.nodes.topics import DATA_QOS, LATCHED_QOS
from diffbot_interception.wire.messages import stamp_ns, yaw_from_quaternion
from diffbot_interception.wire.path_cdr import path_bytes

try:  # a ROS install: tf2 is the authority on map -> odom
    import tf2_ros
except ImportError:  # the PyPI wheels: no tf2
    tf2_ros = None


def in_frame(frames, frame: str) -> bool:
    """The path's header is in ``frame`` and each pose is in it too (or has no frame)."""
    return bool(frames) and frames[0] == frame and all(f in ('', frame) for f in frames[1:])


def plan_bytes(points, frame: str, t_ns: int) -> bytes:
    """The nav_msgs/Path (CDR bytes, numpy-written: 100,000 poses in milliseconds, not the
    seconds rclpy's objects take) of ``points`` (n, 3) (x, y, yaw) in ``frame``, stamped
    ``t_ns`` [ns], that follow_path forwards on ``plan``."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    return path_bytes(np.full(len(pts), int(t_ns), dtype=np.int64), pts[:, :2], pts[:, 2], frame, t_ns)


class MapFrame:
    """``to_odom(points)`` for node ``node`` (its cfg: navigation.*, ros.odom_frame)."""

    def __init__(self, node):
        self.node, nav = node, node.cfg.navigation
        self.frame, self.odom_frame = nav.global_frame, node.cfg.ros.odom_frame
        self.topic, self.max_age = nav.localization_topic, nav.localization_max_age
        self.fix, self.tf = LocalizationFix(), None
        if tf2_ros is not None:
            self.tf = tf2_ros.Buffer()
            self._listener = tf2_ros.TransformListener(self.tf, node)
            return
        node.create_subscription(Odometry, 'odom', self._on_odom, DATA_QOS)
        node.create_subscription(PoseWithCovarianceStamped, self.topic, self._on_pose, LATCHED_QOS)

    def applies(self, frames) -> bool:
        return self.frame != self.odom_frame and in_frame(frames, self.frame)

    def _on_odom(self, msg) -> None:
        p = msg.pose.pose
        self.fix.history.add(stamp_ns(msg.header.stamp) * 1e-9,
                             (p.position.x, p.position.y, yaw_from_quaternion(p.orientation)))

    def _on_pose(self, msg) -> None:
        p = msg.pose.pose
        pose = (p.position.x, p.position.y, yaw_from_quaternion(p.orientation))
        if not all(math.isfinite(v) for v in pose):
            return
        if not self.fix.update(stamp_ns(msg.header.stamp) * 1e-9, pose):
            self.node.get_logger().warn(
                f'{self.topic}: no odometry at its stamp (within 0.25 s): map -> '
                f'{self.odom_frame} not updated', throttle_duration_sec=5.0)

    def remedies(self, why: str) -> str:
        return (f'path in {self.frame!r}, tracked in {self.odom_frame!r}: {why}; publish a '
                f'localization pose (geometry_msgs/PoseWithCovarianceStamped, e.g. AMCL) on '
                f'{self.topic!r} (navigation.localization_topic), or run Nav2 with '
                f'global_frame: {self.odom_frame} (its planner then plans in {self.odom_frame!r})')

    def to_odom(self, points) -> tuple:
        """(points (n, 3) in odom, '') or (None, why: INVALID_PATH's message)."""
        if self.tf is not None:
            return self._by_tf(points)
        now = self.node.get_clock().now().nanoseconds * 1e-9
        age = self.fix.age(now)
        if age is None:
            return None, self.remedies(f'no localization pose on {self.topic!r} matched to odometry yet')
        if self.max_age > 0.0 and age > self.max_age:
            return None, self.remedies(f'the latest localization pose is {age:.1f} s old, beyond '
                                       f'navigation.localization_max_age = {self.max_age:g} s')
        return self.fix.to_odom(points), ''

    def _by_tf(self, points) -> tuple:
        from rclpy.time import Time
        try:
            t = self.tf.lookup_transform(self.odom_frame, self.frame, Time()).transform
        except Exception as exc:  # noqa: BLE001 - tf2's lookup errors have no common base here
            return None, self.remedies(f'tf2 has no {self.frame} -> {self.odom_frame}: {exc}')
        odom_map = (t.translation.x, t.translation.y, yaw_from_quaternion(t.rotation))
        return transform_points(odom_map, points), ''


"""The excitation's wait for the driver's odometry to be recorded (issue 22 item 1).

A recorder that discovers topics subscribes to the driver's ``odom`` only after it has
seen its publisher, a second or more after the excitation node could start: the first
steps would then be in the bag without their odometry.  :class:`OdomWait` subscribes to
``odom`` itself (best effort: it matches any driver's QoS) and says ready once odometry
has arrived here, ``readers`` other subscriptions (the recorder) are on the topic, and
SETTLE seconds have passed since both held (for the driver's side to match them too).
"""
from __future__ import annotations

import time

from nav_msgs.msg import Odometry
from rclpy.qos import qos_profile_sensor_data

SETTLE = 0.5  # [s] from seeing the recorder's odom subscription to ready


class OdomWait:
    """Readiness of ``node``'s ``odom`` topic: odometry arriving and ``readers`` recorders."""

    def __init__(self, node, readers: int):
        self.node, self.readers = node, int(readers)
        self.seen, self.since = 0, None
        self.sub = node.create_subscription(Odometry, 'odom', self._on_odom,
                                            qos_profile_sensor_data)

    def _on_odom(self, _msg) -> None:
        self.seen += 1

    def ready(self) -> bool:
        """Whether odometry arrives and the recorders subscribe to it, SETTLE s ago."""
        others = self.node.count_subscribers(self.sub.topic_name) - 1
        if self.seen == 0 or others < self.readers:
            self.since = None
            return False
        if self.since is None:
            self.since = time.monotonic()
        return time.monotonic() - self.since >= SETTLE

    def why_not(self) -> str:
        """What is missing, for the error after the wait's timeout."""
        topic = self.sub.topic_name
        return f'no odometry on {topic}' if self.seen == 0 else f'no recorder on {topic}'

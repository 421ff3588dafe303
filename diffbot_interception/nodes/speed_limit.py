"""The controller's ``speed_limit`` input: Nav2's nav2_msgs/msg/SpeedLimit (its speed filter).

Nav2's meaning: ``speed_limit`` 0 is no limit; with ``percentage`` it is 0-100 % of the
maximum speed (``limits.v_max`` and ``limits.w_max`` alike), else an absolute cap [m/s] on
|v|.  The newest message is applied at the next sample (:func:`apply`, which writes the
caps into the packed limits, :mod:`diffbot_interception.core.controllers` V_CAP / W_CAP),
and stays until the next one.  Without nav2_msgs (see :mod:`diffbot_interception.nav2_interfaces`)
the input is off, with one log line.  A message outside Nav2's range is refused (warned);
the previous limit stays.
"""
from __future__ import annotations

import math

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from diffbot_interception import nav2_interfaces
from diffbot_interception.core.controllers import V_CAP, V_MAX, W_CAP, W_MAX, speed_caps
from diffbot_interception.nodes.topics import WARN_PERIOD

#: reliable, volatile: matches Nav2's speed filter (rclcpp::QoS(10): reliable, volatile) and a
#: latched (transient local) publisher alike (a transient-local subscription would not match
#: a volatile publisher)
SPEED_LIMIT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)


class SpeedLimitInput:
    """The latest SpeedLimit of ``node`` (None: no limit yet)."""

    def __init__(self, node, topic: str = 'speed_limit'):
        self.node, self.limit = node, None   # (speed_limit, percentage)
        interface = nav2_interfaces.speed_limit()
        self.available = bool(interface)
        if not self.available:
            node.get_logger().info(nav2_interfaces.off_line(f'the {topic} input', interface))
            return
        node.create_subscription(interface.cls, topic, self._on_message, SPEED_LIMIT_QOS)

    def _on_message(self, msg) -> None:
        limit, percentage = float(msg.speed_limit), bool(msg.percentage)
        try:
            speed_caps(limit, percentage, 1.0, 1.0)
        except ValueError as exc:
            self.node.get_logger().warn(f'{exc}: ignored, the previous limit stays',
                                        throttle_duration_sec=WARN_PERIOD)
            return
        if (limit, percentage) != self.limit:
            unit = '%' if percentage else 'm/s'
            self.node.get_logger().info(f'speed limit {limit:g} {unit}' if limit else 'no speed limit')
        self.limit = (limit, percentage)

    def apply(self, lp) -> None:
        """Write the caps of the latest limit into ``lp`` (against its v_max, w_max)."""
        if self.limit is None:
            lp[V_CAP] = lp[W_CAP] = math.nan
            return
        lp[V_CAP], lp[W_CAP] = speed_caps(self.limit[0], self.limit[1], lp[V_MAX], lp[W_MAX])

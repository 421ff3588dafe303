"""The plant's lockstep start gate: step 0 waits until the graph listens.

The plant owns time in lockstep; if it published step 0 before the error transform, the
controller (and a recorder) subscribed, that step would be lost and the run would wait
for a re-send.  :class:`StartGate` opens once every topic has the graph's own
subscribers plus ``ros.wait_for_subscribers`` more (a recorder), and those have had
:data:`SETTLE` seconds to match; it opens anyway after :data:`START_WAIT`, naming what
was missing.  The stall watch allows for it (:data:`diffbot_interception.contract.START_GATE`).
"""
from __future__ import annotations

import time

from diffbot_interception.contract import START_GATE
from diffbot_interception.core.spec import FOLLOWERS

#: subscribers the graph's own nodes have on each topic
GRAPH_SUBSCRIBERS = {'odom': 1, 'clock': 1, 'reference': 2, 'tracking_error': 1, 'cmd_vel': 1,
                     'wheel_states': 0, 'perturbation': 0, 'markers': 0}
#: the same with a path follower as the controller (``controller.name``: rpp, graceful,
#: mppi): it hears /odom (beside the error transform) and neither /reference nor /tracking_error
FOLLOWER_SUBSCRIBERS = dict(GRAPH_SUBSCRIBERS, odom=2, reference=1, tracking_error=0)
START_WAIT, SETTLE = START_GATE, 0.3  # [s] (the stall watch allows for the gate)


class StartGate:
    """Polled by the plant's timer: :meth:`open` is True once step 0 may go out."""

    def __init__(self, node, with_tf: bool):
        self.node, self.extra = node, node.cfg.ros.wait_for_subscribers
        graph = FOLLOWER_SUBSCRIBERS if node.cfg.controller.name in FOLLOWERS else GRAPH_SUBSCRIBERS
        self.gate = dict(graph, **({'tf': 0} if with_tf else {}))
        self.ready_at, self.created_at = None, time.monotonic()

    def missing(self) -> list:
        """The topics (names as remapped: rclpy counts unmapped) short of subscribers."""
        node = self.node
        return [t for t, n in self.gate.items()
                if node.count_subscribers(node.resolve_topic_name(t)) < n + self.extra]

    def open(self) -> bool:
        missing = self.missing()
        now = time.monotonic()
        self.ready_at = None if missing else (self.ready_at or now)
        waited = now - self.created_at
        if missing and waited < START_WAIT:
            return False
        if self.ready_at is not None and now - self.ready_at < SETTLE and waited < START_WAIT:
            return False  # every reader is known; give the writers a moment to match them
        if missing:
            self.node.get_logger().warn(f'starting without subscribers on {", ".join(missing)} '
                                        f'after {START_WAIT:.0f} s')
        return True

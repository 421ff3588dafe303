"""The reference node's standing mode, and its record of the session: one entry per navigation.

:class:`Standing` (``navigation.standing``, README "Standing controller": realtime, paths on ``path.topic``):
the node follows plan after plan; a goal reached or ended idles it, no reference until the
next plan (the controller sends its zero).

:class:`NavigationLog`: a navigation begins with the first plan after an idle spell, takes in
the plans that preempt it (merged: Nav2's replanning is one navigation), and ends when the
goal is reached (``path.goal_tolerance``) or ``navigation_end`` (std_msgs/String from
follow_path_node: succeeded, canceled, failed_to_make_progress, no_valid_control) says so.
Each one is logged as a ``navigation N: ...`` line (bringup prints it) and appended as one
JSON line to ``navigation.log_file`` (core.navigation.NavigationStats: duration, tracking
error, result).
"""
from __future__ import annotations

import json
import math

from std_msgs.msg import String

from diffbot_interception.core.navigation import NavigationStats
from diffbot_interception.core.reference import load_path_kernels
from diffbot_interception.nodes.topics import DATA_QOS

#: the log line's mark, which bringup's progress output picks up
MARK = 'navigation '
#: [ns] a goal the reference node saw reached waits this long for follow_path's own verdict
#: (its goal checker runs at navigation.feedback_rate, 10 Hz by default)
REACHED_GRACE_NS = 300_000_000


class NavigationLog:
    """Begin, merge, sample and end the navigations of one standing reference node."""

    def __init__(self, logger, path: str):
        self.logger, self.path = logger, path
        self.current, self.count = None, 0

    def plan(self, t: float, poses: int) -> None:
        """A plan was taken at ``t`` [s]: a new navigation, or a replan of the current one."""
        if self.current is None:
            self.current = NavigationStats(t, poses)
        else:
            self.current.replan(poses)

    def sample(self, robot_xy, reference_xy) -> None:
        if self.current is not None and robot_xy is not None:
            self.current.sample(math.hypot(robot_xy[0] - reference_xy[0],
                                           robot_xy[1] - reference_xy[1]))

    def end(self, t: float, result: str) -> None:
        """The navigation ends at ``t`` [s] with ``result``; nothing if none is under way."""
        if self.current is None:
            return
        self.count += 1
        record = self.current.summary(t, result, self.count)
        self.current = None
        mean = record['tracking_error_mean_m']
        self.logger.info(f'{MARK}{self.count}: {result}, {record["duration_s"]:.1f} s, '
                         f'{record["plans"]} plan(s), tracking error mean '
                         f'{"n/a" if mean is None else f"{mean:.3f} m"}')
        if self.path:
            try:
                with open(self.path, 'a') as fh:
                    fh.write(json.dumps(record) + '\n')
            except OSError as exc:
                self.logger.error(f'navigation.log_file {self.path}: {exc}')


class Standing:
    """The standing mode of reference node ``node``: its ``ref`` (None: idle) ends with the
    goal; :attr:`log` records the navigations."""

    def __init__(self, node):
        self.node = node
        self.log = NavigationLog(node.get_logger(), node.cfg.navigation.log_file)
        node.create_subscription(String, 'navigation_end', self._on_navigation_end, DATA_QOS)
        self.reached_at = None  # [ns] when the reference node saw the goal reached
        load_path_kernels(node.cfg)  # now, not when the first plan comes

    def reached(self, now_ns: int) -> None:
        """The reference node saw the goal reached (``path.goal_tolerance``): the navigation
        ends ``reached``, unless follow_path is in the graph and its verdict comes within
        REACHED_GRACE_NS: the navigator gets that one, so the record says the same."""
        if self.reached_at is None:
            self.reached_at = now_ns
            self.node.get_logger().info('goal reached: robot within path.goal_tolerance of the end')
        if (self.node.count_publishers('navigation_end') == 0
                or now_ns - self.reached_at >= REACHED_GRACE_NS):
            self.idle('reached')

    def _on_navigation_end(self, msg) -> None:
        """follow_path_node ended the goal (its result's name): idle; a plan still being
        prepared (:mod:`.replanner`) is dropped with it."""
        if getattr(self.node, 'replanner', None) is not None:
            self.node.replanner.discard()
        if self.node.ref is not None:
            self.idle(msg.data)

    def idle(self, result: str) -> None:
        """No reference until the next plan; the navigation ends with ``result``."""
        node = self.node
        node.ref, self.reached_at = None, None
        self.log.end(node.time.elapsed(node.get_clock().now().nanoseconds), result)

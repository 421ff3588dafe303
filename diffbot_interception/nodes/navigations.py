"""The reference node's record of a standing session: one entry per navigation.

A navigation begins with the first plan after an idle spell, takes in the plans that
preempt it (merged: Nav2's replanning is one navigation), and ends when the goal is reached
(``path.goal_tolerance``) or ``navigation_end`` (std_msgs/String from follow_path_node:
succeeded, canceled, failed_to_make_progress, no_valid_control) says so.  Each one is
logged as a ``navigation N: ...`` line (bringup prints it) and appended as one JSON line to
``navigation.log_file`` (core.navigation.NavigationStats: duration, tracking error, result).
"""
from __future__ import annotations

import json
import math

from diffbot_interception.core.navigation import NavigationStats

#: the log line's mark, which bringup's progress output picks up
MARK = 'navigation '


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

"""A standing controller's judgement of a navigation, free of ROS: path checks, progress, goal.

What Nav2's controller server asks of its plugins, written for our follower
(:mod:`diffbot_interception.nodes.follow_path_node` calls these):

- :func:`check_path`: the reasons Nav2 answers ``INVALID_PATH`` (empty, one pose, a
  non-finite pose) and the frame rule of the standing controller (it tracks in
  ``ros.odom_frame``; a path in ``navigation.global_frame`` is moved into it first by
  nodes/map_frame.py, one in any other frame is refused, naming the remedies).
- :class:`ProgressChecker`: Nav2's ``SimpleProgressChecker`` (nav2_controller
  ``simple_progress_checker.cpp``): the robot must leave a circle of
  ``required_movement_radius`` [m] about where it was last reset within
  ``movement_time_allowance`` [s]; leaving it moves the circle.
- :class:`GoalChecker`: Nav2's ``SimpleGoalChecker``: within ``xy_goal_tolerance`` [m] of
  the path's last pose and ``yaw_goal_tolerance`` [rad] of its heading.
- :class:`NavigationStats`: the metrics of one navigation (its goal and the replans that
  preempted it): duration, the robot's distance to the reference (mean, max), result.

Error codes are named as Nav2's ``FollowPath.Result`` constants (strings here; the node maps
them to the message's numbers).
"""
from __future__ import annotations

import math

import numpy as np

#: a controller_id that names our follower ('' means the only one, as in Nav2)
CONTROLLER_IDS = ('', 'FollowPath', 'diffbot_interception')


def frame_remedy(frame: str, odom_frame: str) -> str:
    """Why a path in ``frame`` cannot be followed, and the two remedies (issue 21 item 9)."""
    return (f'path frame_id {frame!r} is neither the tracking frame {odom_frame!r} nor '
            f'navigation.global_frame: run Nav2 with global_frame: {odom_frame} (its planner then '
            f'plans in {odom_frame!r}), or plan in navigation.global_frame (map), which is moved '
            f'into {odom_frame!r} by tf2 or a localization pose topic (navigation.localization_topic, '
            f'e.g. amcl_pose)')


def check_path(points, frames, odom_frame: str) -> str:
    """'' when a path can be followed, else the reason (Nav2's ``INVALID_PATH``).

    Parameters
    ----------
    points : array_like, shape (n, 3)
        x [m], y [m], yaw [rad] of each pose.
    frames : sequence of str
        The path header's frame_id followed by each pose's (an empty pose frame means the
        header's, as Nav2 reads it).
    odom_frame : str
        The frame the controller tracks in (``ros.odom_frame``).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) == 0:
        return 'the path is empty'
    if len(pts) == 1:
        return 'the path has one pose: need at least two'
    bad = np.flatnonzero(~np.isfinite(pts).all(axis=1))
    if bad.size:
        return f'pose {int(bad[0])} of {len(pts)} is not finite'
    for frame in frames:
        if frame and frame != odom_frame:
            return frame_remedy(frame, odom_frame)
    if not frames or not frames[0]:
        return f'the path has no frame_id (expected {odom_frame!r})'
    return ''


def path_length(points) -> float:
    """Length [m] of the polyline ``points`` (n, >=2)."""
    pts = np.asarray(points, dtype=float)[:, :2]
    return float(np.hypot(*np.diff(pts, axis=0).T).sum()) if len(pts) > 1 else 0.0


def remaining_length(points, x: float, y: float) -> float:
    """Distance to goal [m] along the path from its vertex nearest (x, y), as Nav2's
    controller server reports it (``nav2_util::geometry_utils::calculate_path_length`` from
    the closest pose)."""
    pts = np.asarray(points, dtype=float)[:, :2]
    k = int(np.argmin(np.hypot(pts[:, 0] - x, pts[:, 1] - y)))
    return math.hypot(pts[k, 0] - x, pts[k, 1] - y) + path_length(pts[k:])


def wrap(angle: float) -> float:
    """``angle`` wrapped to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class ProgressChecker:
    """Nav2's SimpleProgressChecker: has the robot moved ``radius`` [m] within ``allowance`` [s]?"""

    def __init__(self, radius: float, allowance: float):
        self.radius, self.allowance = float(radius), float(allowance)
        self._origin = None  # (t [s], x [m], y [m]) where the circle was last reset

    def reset(self) -> None:
        self._origin = None

    def check(self, t: float, x: float, y: float) -> bool:
        """False once the robot stayed within ``radius`` of the circle's centre longer than
        ``allowance`` (FAILED_TO_MAKE_PROGRESS); the first call centres the circle."""
        if self._origin is None or math.hypot(x - self._origin[1], y - self._origin[2]) > self.radius:
            self._origin = (t, x, y)
            return True
        return t - self._origin[0] <= self.allowance


class GoalChecker:
    """Nav2's SimpleGoalChecker: within ``xy`` [m] and ``yaw`` [rad] of the goal pose."""

    def __init__(self, xy: float, yaw: float):
        self.xy, self.yaw = float(xy), float(yaw)

    def reached(self, pose, goal) -> bool:
        """``pose`` and ``goal`` are (x [m], y [m], yaw [rad])."""
        return (math.hypot(pose[0] - goal[0], pose[1] - goal[1]) <= self.xy
                and abs(wrap(pose[2] - goal[2])) <= self.yaw)


class NavigationStats:
    """The metrics of one navigation: from its first plan to its end, the replans merged."""

    def __init__(self, t_start: float, poses: int):
        self.t_start, self.plans, self.poses = float(t_start), 1, int(poses)
        self.n, self.sum_d, self.max_d = 0, 0.0, 0.0

    def replan(self, poses: int) -> None:
        self.plans += 1
        self.poses = int(poses)

    def sample(self, distance: float) -> None:
        """The robot's distance [m] to the reference at one sample."""
        if math.isfinite(distance):
            self.n += 1
            self.sum_d += distance
            self.max_d = max(self.max_d, distance)

    def summary(self, t_end: float, result: str, number: int) -> dict:
        """The navigation's record (one line of navigations.jsonl)."""
        return {'navigation': number, 'result': result, 'plans': self.plans,
                'poses': self.poses, 'duration_s': round(t_end - self.t_start, 3),
                'tracking_error_mean_m': round(self.sum_d / self.n, 4) if self.n else None,
                'tracking_error_max_m': round(self.max_d, 4) if self.n else None,
                'samples': self.n}


def goal_pose(points) -> tuple:
    """The pose a path ends in as our follower holds it: its last point, heading along its
    last segment (the reference's heading is the path's tangent; it does not turn in place
    to the last pose's orientation)."""
    pts = np.asarray(points, dtype=float)
    dx, dy = pts[-1, 0] - pts[-2, 0], pts[-1, 1] - pts[-2, 1]
    return float(pts[-1, 0]), float(pts[-1, 1]), math.atan2(dy, dx)


class GoalJudge:
    """One FollowPath goal's verdict at each check: '' (go on) or a Nav2 error-code name.

    ``step(t, pose, reference_xy)``: ``t`` [s] on the node's clock, ``pose`` (x, y, yaw) the
    latest odometry (None: none yet), ``reference_xy`` the latest reference position since
    the goal began (None: none yet).  Returns ``(code, message)``: ``('NONE', ...)`` at the
    goal, ``'FAILED_TO_MAKE_PROGRESS'``, ``'NO_VALID_CONTROL'``, else ``('', '')``.
    """

    def __init__(self, points, t_start: float, nav):
        self.points = np.asarray(points, dtype=float)[:, :2]
        self.goal = goal_pose(points)
        self.t_start = float(t_start)
        self.progress = ProgressChecker(nav.required_movement_radius, nav.movement_time_allowance)
        self.checker = GoalChecker(nav.xy_goal_tolerance, nav.yaw_goal_tolerance)
        self.max_error = float(nav.max_tracking_error)

    def step(self, t: float, pose, reference_xy) -> tuple:
        if pose is None:   # no odometry: the progress checker's clock runs all the same
            if t - self.t_start > self.progress.allowance:
                return 'FAILED_TO_MAKE_PROGRESS', f'no odometry for {t - self.t_start:.1f} s'
            return '', ''
        if self.checker.reached(pose, self.goal):
            return 'NONE', (f'goal reached: ({pose[0]:.3f}, {pose[1]:.3f}) within '
                            f'{self.checker.xy:g} m, {self.checker.yaw:g} rad')
        if not self.progress.check(t, pose[0], pose[1]):
            return 'FAILED_TO_MAKE_PROGRESS', (
                f'the robot moved less than {self.progress.radius:g} m in '
                f'{self.progress.allowance:g} s (navigation.required_movement_radius, '
                'navigation.movement_time_allowance)')
        if reference_xy is not None:
            error = math.hypot(pose[0] - reference_xy[0], pose[1] - reference_xy[1])
            if error > self.max_error:
                return 'NO_VALID_CONTROL', (f'the robot is {error:.2f} m from the reference, '
                                            f'beyond navigation.max_tracking_error = '
                                            f'{self.max_error:g} m')
        return '', ''

    def distance_to_goal(self, pose) -> float:
        """Feedback: the path length left from the vertex nearest the robot [m]."""
        if pose is None:
            return path_length(self.points)
        return remaining_length(self.points, pose[0], pose[1])

"""A stand-in navigator playing Nav2's bt_navigator on ``follow_path`` (nav2_msgs/action/FollowPath).

Written for the driver-restart test and the standing soak (it is not a copy of Nav2's BT
node: it does what that node does on the wire): build a goal from (x, y) points (each pose's
heading along the path), send it, keep its feedback, cancel it, read its result (status,
error_code, error_msg).  It runs on a test :class:`~diffbot_interception.testing.listener.
Listener`'s node and spins it while it waits (``lis.spin_for``), so stand-ins on the same
node (a driver) keep running.
"""
from __future__ import annotations

import math
import time

from diffbot_interception.nav2_interfaces import follow_path


def line(x0, y0, x1, y1, n=21):
    """``n`` points evenly from (x0, y0) to (x1, y1) [m]."""
    return [(x0 + (x1 - x0) * k / (n - 1), y0 + (y1 - y0) * k / (n - 1)) for k in range(n)]


class Navigator:
    """bt_navigator's part: send a goal, keep its feedback, cancel, read the result.

    A goal is a dict: ``sent`` (monotonic s), ``feedback`` [(t, distance_to_goal, speed)],
    ``handle``, ``result`` (the future); after :meth:`wait` also ``status``, ``code``,
    ``msg``, ``ended``.
    """

    def __init__(self, lis, server_timeout: float = 60.0):
        from rclpy.action import ActionClient
        self.action = follow_path().cls
        self.lis, self.client = lis, ActionClient(lis.node, self.action, 'follow_path')
        if not lis.spin_for(server_timeout, lambda: self.client.server_is_ready()):
            raise RuntimeError(f'no follow_path server within {server_timeout:g} s')

    def goal(self, points, frame='odom', controller_id=''):
        from geometry_msgs.msg import PoseStamped
        goal = self.action.Goal(controller_id=controller_id)
        goal.path.header.frame_id = frame
        for k, (x, y) in enumerate(points):
            nx, ny = points[min(k + 1, len(points) - 1)]
            px, py = points[max(k - 1, 0)]
            yaw = math.atan2(ny - py, nx - px)
            pose = PoseStamped()
            pose.header.frame_id = frame
            pose.pose.position.x, pose.pose.position.y = float(x), float(y)
            pose.pose.orientation.z, pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            goal.path.poses.append(pose)
        return goal

    def send(self, goal, timeout: float = 30.0) -> dict:
        g = {'feedback': [], 'sent': time.monotonic()}
        future = self.client.send_goal_async(goal, feedback_callback=lambda m: g['feedback'].append(
            (time.monotonic(), m.feedback.distance_to_goal, m.feedback.speed)))
        if not self.lis.spin_for(timeout, future.done):
            raise RuntimeError(f'goal not answered within {timeout:g} s')
        g['handle'] = future.result()
        if not g['handle'].accepted:
            raise RuntimeError('goal rejected')
        g['result'] = g['handle'].get_result_async()
        return g

    def wait(self, g, timeout: float = 40.0) -> dict:
        if not self.lis.spin_for(timeout, g['result'].done):
            raise RuntimeError(f'no result within {timeout:g} s')
        answer = g['result'].result()
        g.update(status=answer.status, code=answer.result.error_code,
                 msg=answer.result.error_msg, ended=time.monotonic())
        return g

    def cancel(self, g, timeout: float = 20.0) -> None:
        future = g['handle'].cancel_goal_async()
        if not self.lis.spin_for(timeout, future.done):
            raise RuntimeError(f'cancel not answered within {timeout:g} s')

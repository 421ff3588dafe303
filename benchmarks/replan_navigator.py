"""The stand-in navigator of bench_replan: Nav2's replanning, a new FollowPath goal every second.

A process of its own (as bt_navigator is): it reads /odom, and every ``--period`` seconds
sends a FollowPath goal (preempting the one before, as bt_navigator's replanning does) whose
path starts at the robot's pose and heading and spirals out to the left (curvature
1 / (R0 + GROW * s)): first one followed ``--steady`` seconds without replans, then
``--replans`` goals of ``--poses`` poses POSE_STEP apart, then one of
``--big-poses`` poses BIG_STEP apart, followed for ``--after`` seconds, then cancelled.  At
the end it writes ``--out`` JSON: one record per goal (poses, build [s]: making the goal's
Python objects, sent / written (serialized) / accepted [system time ns]).

Usage: ``python replan_navigator.py --out nav.json [--replans 30] [--poses 2000]
[--big-poses 100000]`` (ROS_DOMAIN_ID from the environment).
"""
from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

R0, GROW = 1.5, 0.05          # [m], [-] the spiral's first radius and its growth per metre
POSE_STEP = BIG_STEP = 0.01   # [m] pose spacing (2,000 poses: 20 m, never reached in the run)


def spiral(x0: float, y0: float, th0: float, n: int, step: float) -> np.ndarray:
    """(n, 3) poses (x, y, yaw) from (x0, y0) heading th0, curving left ever more gently."""
    s = np.arange(n) * step
    th = th0 + np.log1p(GROW * s / R0) / GROW   # integral of ds / (R0 + GROW s)
    mid = np.concatenate(([th0], 0.5 * (th[1:] + th[:-1])))
    x = x0 + np.concatenate(([0.0], np.cumsum(np.cos(mid[1:]) * step)))
    y = y0 + np.concatenate(([0.0], np.cumsum(np.sin(mid[1:]) * step)))
    return np.column_stack((x, y, th))


class Navigator:
    def __init__(self):
        import rclpy
        from nav_msgs.msg import Odometry
        from rclpy.action import ActionClient

        from diffbot_interception.nav2_interfaces import follow_path
        rclpy.init()
        self.rclpy, self.node = rclpy, rclpy.create_node('stand_in_navigator')
        interface = follow_path()
        if not interface:
            raise SystemExit(f'replan_navigator: no FollowPath interface: {interface.reason}')
        self.FollowPath, self.pose, self.records = interface.cls, None, []
        self.client = ActionClient(self.node, self.FollowPath, 'follow_path')
        self.node.create_subscription(Odometry, 'odom', self._on_odom, 10)

    def _on_odom(self, msg) -> None:
        p, q = msg.pose.pose, msg.pose.pose.orientation
        self.pose = (p.position.x, p.position.y,
                     math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z)))

    def spin_for(self, seconds: float, until=None) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (until and until()):
            self.rclpy.spin_once(self.node, timeout_sec=min(0.02, max(0.0, end - time.monotonic())))

    def goal(self, poses: np.ndarray):
        from geometry_msgs.msg import PoseStamped
        goal = self.FollowPath.Goal(controller_id='FollowPath')
        goal.path.header.frame_id = 'odom'
        out = []
        for x, y, th in poses.tolist():
            pose = PoseStamped()
            pose.header.frame_id = 'odom'
            pose.pose.position.x, pose.pose.position.y = x, y
            pose.pose.orientation.z, pose.pose.orientation.w = math.sin(th / 2), math.cos(th / 2)
            out.append(pose)
        goal.path.poses = out
        return goal

    def send(self, n: int, step: float) -> dict:
        t0 = time.monotonic()
        goal = self.goal(spiral(*self.pose, n, step))
        record = {'poses': n, 'build_s': round(time.monotonic() - t0, 3), 'sent_ns': time.time_ns()}
        future = self.client.send_goal_async(goal)
        record['written_ns'] = time.time_ns()   # serialized and handed to DDS
        future.add_done_callback(lambda f: record.update(accepted_ns=time.time_ns(),
                                                         handle=f.result()))
        self.records.append(record)
        return record


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--out', required=True, help='JSON file of the goals sent')
    p.add_argument('--replans', type=int, default=30, help='goals of --poses poses (default 30)')
    p.add_argument('--poses', type=int, default=2000, help='poses per replan (default 2000)')
    p.add_argument('--big-poses', type=int, default=100000, help='poses of the last goal (0: none)')
    p.add_argument('--period', type=float, default=1.0, help='[s] between goals (default 1)')
    p.add_argument('--after', type=float, default=25.0, help='[s] the big goal is followed')
    p.add_argument('--steady', type=float, default=10.0,
                   help='[s] a first goal followed before the replans start (0: none)')
    args = p.parse_args(argv)
    nav = Navigator()
    if not nav.client.wait_for_server(timeout_sec=90.0):
        raise SystemExit('replan_navigator: no follow_path server within 90 s')
    nav.spin_for(30.0, lambda: nav.pose is not None)
    if nav.pose is None:
        raise SystemExit('replan_navigator: no odom within 30 s')
    nav.spin_for(1.0)
    if args.steady:   # one goal followed without replans: the machine's own jitter
        nav.send(args.poses, POSE_STEP)
        nav.spin_for(args.steady)
    next_at = time.monotonic()
    for _ in range(args.replans):
        nav.spin_for(max(0.0, next_at - time.monotonic()))
        nav.send(args.poses, POSE_STEP)
        next_at += args.period
    if args.big_poses:
        nav.spin_for(max(0.0, next_at - time.monotonic()))
        nav.send(args.big_poses, BIG_STEP)
    nav.spin_for(args.after)
    last = nav.records[-1].get('handle')
    if last is not None:
        last.cancel_goal_async()
        nav.spin_for(3.0)
    with open(args.out, 'w') as fh:
        json.dump([{k: v for k, v in r.items() if k != 'handle'} for r in nav.records], fh)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

"""Two ends of nav2_msgs over Fast DDS, each a process of its own, for test_nav2_msgs.py.

``python nav2_action_peer.py server``: a stand-in FollowPath server on ``follow_path`` (not
our controller: it checks the goal as Nav2's controller server would and walks a fraction
along the received path), and a latched ``speed_limit`` publisher (SpeedLimit, 42 %).
Goals: an unknown ``controller_id`` -> aborted, INVALID_CONTROLLER; fewer than two poses ->
aborted, INVALID_PATH; else ``FEEDBACKS`` feedbacks (distance_to_goal: the path's length
times 1 - k/(FEEDBACKS-1); speed: SPEED) and succeeded with NONE.  Prints ``ready``.

``python nav2_action_peer.py client GOALS.json``: sends each goal of the file in turn
(``{"name", "controller_id", "frame", "points": [[x, y], ...]}``) and prints one JSON line
per goal (status, error_code, error_msg, feedback), then one with what it saw of the
server's endpoints (type names and RIHS01 hashes on the wire) and the SpeedLimit it got.
"""
import json
import math
import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.action import ActionClient, ActionServer, GoalResponse
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from diffbot_interception.nav2_interfaces import follow_path, speed_limit

FEEDBACKS, SPEED, PERIOD = 10, 0.3, 0.05
CONTROLLERS = ('', 'FollowPath')   # Nav2's default controller id, and empty: the only one
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
FEEDBACK_TOPIC = '/follow_path/_action/feedback'


def path_length(poses) -> float:
    pts = [(p.pose.position.x, p.pose.position.y) for p in poses]
    return sum(math.dist(a, b) for a, b in zip(pts, pts[1:]))


def serve(node, FollowPath, SpeedLimit) -> None:
    limit = SpeedLimit(percentage=True, speed_limit=42.0)
    limit.header.frame_id = 'odom'
    node.create_publisher(SpeedLimit, 'speed_limit', LATCHED).publish(limit)
    Result = FollowPath.Result

    def execute(goal_handle):
        req, result = goal_handle.request, Result()
        if req.controller_id not in CONTROLLERS:
            result.error_code = Result.INVALID_CONTROLLER
            result.error_msg = f'no controller {req.controller_id!r}'
            goal_handle.abort()
            return result
        if len(req.path.poses) < 2:
            result.error_code = Result.INVALID_PATH
            result.error_msg = f'{len(req.path.poses)} pose(s): need two'
            goal_handle.abort()
            return result
        deadline = time.monotonic() + 5.0   # the client's feedback reader, seen by discovery
        while node.count_subscribers(FEEDBACK_TOPIC) < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        length = path_length(req.path.poses)
        for k in range(FEEDBACKS):
            goal_handle.publish_feedback(FollowPath.Feedback(
                distance_to_goal=length * (1.0 - k / (FEEDBACKS - 1)), speed=SPEED))
            time.sleep(PERIOD)
        last = req.path.poses[-1].pose.position
        goal_handle.succeed()
        result.error_code = Result.NONE
        result.error_msg = (f'{len(req.path.poses)} poses in {req.path.header.frame_id}, '
                            f'last ({last.x:.3f}, {last.y:.3f})')
        return result

    ActionServer(node, FollowPath, 'follow_path', execute_callback=execute,
                 goal_callback=lambda goal: GoalResponse.ACCEPT)
    print('ready', flush=True)
    rclpy.spin(node)


def goal_of(FollowPath, spec):
    goal = FollowPath.Goal(controller_id=spec['controller_id'])
    goal.path.header.frame_id = spec['frame']
    for x, y in spec['points']:
        pose = PoseStamped()
        pose.header.frame_id = spec['frame']
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.w = 1.0
        goal.path.poses.append(pose)
    return goal


def wait(node, future, timeout: float):
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done():
        raise SystemExit(f'no answer within {timeout} s')
    return future.result()


def send(node, client, FollowPath, spec) -> dict:
    feedback = []
    sent = client.send_goal_async(goal_of(FollowPath, spec), feedback_callback=lambda m: feedback.append(
        [m.feedback.distance_to_goal, m.feedback.speed]))
    handle = wait(node, sent, 20.0)
    if not handle.accepted:
        return {'name': spec['name'], 'accepted': False}
    answer = wait(node, handle.get_result_async(), 30.0)
    return {'name': spec['name'], 'accepted': True, 'status': answer.status,
            'error_code': answer.result.error_code, 'error_msg': answer.result.error_msg,
            'feedback': feedback}


def endpoints(node) -> dict:
    seen = {}
    for topic in (FEEDBACK_TOPIC, '/speed_limit'):
        seen[topic] = [[i.topic_type, str(i.topic_type_hash)]
                       for i in node.get_publishers_info_by_topic(topic)]
    return seen


def request(node, FollowPath, SpeedLimit, goals_file) -> None:
    got = []
    node.create_subscription(SpeedLimit, 'speed_limit', got.append, LATCHED)
    client = ActionClient(node, FollowPath, 'follow_path')
    if not client.wait_for_server(timeout_sec=30.0):
        raise SystemExit('no follow_path server within 30 s')
    with open(goals_file) as fh:
        for spec in json.load(fh):
            print(json.dumps(send(node, client, FollowPath, spec)), flush=True)
    deadline = time.monotonic() + 10.0
    while not got and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    limits = [[m.header.frame_id, m.percentage, m.speed_limit] for m in got]
    print(json.dumps({'endpoints': endpoints(node), 'speed_limit': limits}), flush=True)


def main() -> None:
    fp, sl = follow_path(), speed_limit()
    if not (fp and sl):
        raise SystemExit(fp.reason or sl.reason)
    rclpy.init()
    node = rclpy.create_node(f'nav2_peer_{sys.argv[1]}')
    try:
        if sys.argv[1] == 'server':
            serve(node, fp.cls, sl.cls)
        else:
            request(node, fp.cls, sl.cls, sys.argv[2])
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()

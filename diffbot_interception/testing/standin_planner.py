"""A stand-in planner for the path tests: publishes nav_msgs/Path on ``plan`` as Nav2's planner does.

Run as a process of its own: ``python standin_planner.py SCHEDULE.json``.  The schedule is a
list of ``{"at": t [s of sim time, or null: at once], "frame": "odom", "points": [[x, y], ...],
"latched": true}`` entries; each is published once /clock reaches ``at`` (null: right away,
before any clock; with ``"wait_subscriber": true`` not before the topic has a subscriber), in order.  Points
may hold NaN (written as null in JSON).  The planner knows
nothing of the reference node: it only publishes what it is told, like a real planner.
"""
import json
import math
import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from diffbot_interception.core.timebase import ns
from diffbot_interception.wire.messages import set_time

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
VOLATILE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def path_msg(entry, stamp_s: float) -> Path:
    msg = Path()
    msg.header.frame_id = entry.get('frame', 'odom')
    set_time(msg.header.stamp, ns(stamp_s))
    pts = entry['points']
    for i, (x, y) in enumerate(pts):
        x, y = (math.nan if x is None else x), (math.nan if y is None else y)
        pose = PoseStamped()
        pose.header = msg.header
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        nxt = pts[min(i + 1, len(pts) - 1)]  # a planner's yaw: toward the next pose (NaN ok)
        yaw = math.atan2((math.nan if nxt[1] is None else nxt[1]) - y,
                         (math.nan if nxt[0] is None else nxt[0]) - x)
        pose.pose.orientation.z, pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        msg.poses.append(pose)
    return msg


def listening(node, latched: bool) -> bool:
    """The node named 'reference' has a subscription on plan that a publisher of this
    durability reaches (a volatile one only a volatile subscription), for half a second."""
    subs = [i for i in node.get_subscriptions_info_by_topic('plan') if i.node_name == 'reference'
            and (latched or i.qos_profile.durability == DurabilityPolicy.VOLATILE)]
    if subs and not hasattr(node, 'heard_at'):
        node.heard_at = time.monotonic()
    return bool(subs) and time.monotonic() - node.heard_at > 0.5


def main() -> None:
    with open(sys.argv[1]) as fh:
        schedule = json.load(fh)
    rclpy.init()
    node = rclpy.create_node('standin_planner')
    pubs = {True: node.create_publisher(Path, 'plan', LATCHED),
            False: node.create_publisher(Path, 'plan', VOLATILE)}
    now = {'t': None}
    node.create_subscription(Clock, 'clock', lambda m: now.update(
        t=m.clock.sec + 1e-9 * m.clock.nanosec), 100)
    # built before any clock: 100,000 PoseStamped take seconds to build in Python, in which a
    # lockstep graph at several thousand steps/s would run past the entry's time (and its end)
    pending = [(entry, path_msg(entry, 0.0)) for entry in schedule]
    deadline = time.monotonic() + 600.0
    while pending and time.monotonic() < deadline:
        entry, msg = pending[0]
        pub = pubs[entry.get('latched', True)]
        due = entry['at'] is None or (now['t'] is not None and now['t'] >= entry['at'])
        if entry.get('wait_subscriber') and not listening(node, entry.get('latched', True)):
            due = False  # not before the reference node listens (else a volatile one is lost)
        if due:
            set_time(msg.header.stamp, ns(now['t'] or 0.0))
            pub.publish(msg)
            print(f'published {len(entry["points"])} poses (frame {entry.get("frame", "odom")}) '
                  f'at t = {now["t"]}', flush=True)
            pending.pop(0)
            time.sleep(entry.get('pause', 0.2))  # the reference node handles them in order
            continue
        rclpy.spin_once(node, timeout_sec=0.01)
    while True:  # stay up (latched samples live in this process) until bringup's test ends it
        rclpy.spin_once(node, timeout_sec=0.1)


if __name__ == '__main__':
    main()

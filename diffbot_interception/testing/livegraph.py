"""Helpers of the live-graph tests: recorded series, log lines, parameter calls, statuses."""
import re

from mcap_ros2.reader import read_ros2_messages

from diffbot_interception.wire.messages import stamp_ns

NEW_GAINS = [20.0, 40.0]  # the gains set live (the paper's are far from these)


def series(bag, topic):
    """``{stamp [ns]: message}`` of a topic (first message per stamp, as recorded)."""
    out = {}
    for m in read_ros2_messages(str(bag / 'bag_0.mcap'), topics=[topic]):
        out.setdefault(stamp_ns(m.ros_msg.header.stamp), m.ros_msg)
    return out


def switch_time(run_dir, node):
    """Scenario time [s] and text of the node's one 'parameters applied' log line."""
    found = re.findall(r'parameters applied from t = ([0-9.]+) s: (.*)',
                       (run_dir / 'logs' / f'{node}.log').read_text())
    assert len(found) == 1, found
    return float(found[0][0]), found[0][1]


def event_stamp(bag, node):
    """Stamp [ns] of ``node``'s change events (one per parameter, all of one request)."""
    stamps = [stamp_ns(m.ros_msg.stamp) for m in read_ros2_messages(
        str(bag / 'bag_0.mcap'), topics=['/parameter_events'])
        if m.ros_msg.node == node and m.ros_msg.changed_parameters]
    assert stamps and len(set(stamps)) == 1, stamps
    return stamps[0]


def call(lis, future, timeout=10.0):
    """Spin the listener until a parameter service answers; the response's results."""
    lis.spin_for(timeout, until=future.done)
    assert future.done(), 'no answer from the parameter service'
    return future.result().results


def statuses(bag):
    """``[(node, level, message, {key: value})]`` of every recorded /diagnostics status."""
    out = []
    for m in read_ros2_messages(str(bag / 'bag_0.mcap'), topics=['/diagnostics']):
        for s in m.ros_msg.status:
            out.append((s.name, s.level[0] if isinstance(s.level, bytes) else s.level, s.message,
                        {kv.key: kv.value for kv in s.values}))
    return out

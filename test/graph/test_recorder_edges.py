"""Recorder edge cases in real graphs over Fast DDS (separate processes).

Several publishers on one topic (sequence numbers are per publisher), a best-effort
publisher joining a reliable one, a topic that appears late, a second type on a
topic, and the discovery defaults of the standalone recorder. The publishers are the
script of test_recorder_graph.py. Each test claims its own domain.
"""
import os
import signal
import subprocess
import time

import psutil
from test_recorder_graph import independent_messages, publisher_args, recorder_args, stop, wait_exit, wait_for_log

from diffbot_interception.testing.rosgraph import DATA_ONLY, next_domain


def xs_by_topic(bag):
    """``{topic: [payload x, ...]}`` in file order, decoded by mcap_ros2."""
    out = {}
    for m in independent_messages(bag / 'bag_0.mcap'):
        msg = m.ros_msg
        x = msg.linear.x if hasattr(msg, 'linear') else msg.pose.pose.position.x
        out.setdefault(m.channel.topic, []).append(x)
    return out


def closing_line(recorder, topic):
    """The recorder's closing count line of a topic, without the log prefix."""
    return next(ln.split(']: ', 1)[1] for ln in recorder.log_path.read_text().splitlines()
                if f']: {topic}: ' in ln and 'received' in ln)


def test_two_publishers_on_one_topic_give_no_false_gaps(spawn, tmp_path):
    domain = next_domain()
    bag = tmp_path / 'bag'
    recorder = spawn('recorder', recorder_args(bag, DATA_ONLY), domain)
    first = spawn('first', publisher_args(400, 200, ['/odom'], '--hold-at', '200'), domain)
    wait_for_log(first, 'HOLDING')  # the first is at 200 (and waits) when the second starts at 1
    second = spawn('second', publisher_args(200, 200, ['/odom'], '--offset', '10000'), domain)
    assert wait_exit(first) == 0 and wait_exit(second) == 0
    assert stop(recorder) == 0
    xs = xs_by_topic(bag)['/odom']
    assert [x for x in xs if x < 10000] == list(range(400))
    assert [x for x in xs if x >= 10000] == list(range(10000, 10200))
    assert closing_line(recorder, '/odom') == '/odom: 600 received'  # no "missed"


def test_best_effort_publisher_joining_a_reliable_one_is_heard(spawn, tmp_path):
    """The recorder subscribed reliable; a best-effort publisher cannot match that, so the
    recorder subscribes again (best effort) and drops what both subscriptions deliver.

    The reliable publisher is stopped (SIGSTOP) while the recorder subscribes again, so
    its process learns of the new subscription only after the best-effort publisher is
    done: the race of a loaded machine, every time. Removing the old subscription before
    the writer sends to the new one loses the writer's next messages."""
    domain = next_domain()
    bag = tmp_path / 'bag'
    recorder = spawn('recorder', recorder_args(bag, DATA_ONLY), domain)
    reliable = spawn('reliable', publisher_args(600, 200, ['/odom']), domain)
    wait_for_log(reliable, 'PUBLISHING')
    reliable.send_signal(signal.SIGSTOP)
    try:
        best = spawn('best_effort', publisher_args(200, 200, ['/odom'], '--offset', '10000',
                                                   '--best-effort'), domain)
        assert wait_exit(best) == 0, best.log_path.read_text()
        wait_for_log(recorder, 'subscribing again (best_effort, volatile)')
    finally:
        reliable.send_signal(signal.SIGCONT)
    assert wait_exit(reliable) == 0, reliable.log_path.read_text()
    wait_for_log(recorder, 'the replaced subscription removed after')  # the handover ends
    assert stop(recorder) == 0
    log = recorder.log_path.read_text()
    assert log.count('subscribing again (best_effort, volatile)') == 1
    assert 'DONE 600' in reliable.log_path.read_text() and 'DONE 200' in best.log_path.read_text()
    xs = xs_by_topic(bag)['/odom']
    mine = [x for x in xs if x < 10000]
    assert sorted(mine) == list(range(600)), \
        f'reliable messages lost {sorted(set(range(600)) - set(mine))[:20]} or repeated'
    heard = [x for x in xs if x >= 10000]
    assert heard == sorted(set(heard)) and len(heard) >= 190  # best effort may drop a few
    assert closing_line(recorder, '/odom').startswith(f'/odom: {600 + len(heard)} received')


def test_topic_that_appears_late_is_recorded_whole(spawn, tmp_path):
    domain = next_domain()
    bag = tmp_path / 'bag'
    recorder = spawn('recorder', recorder_args(bag, DATA_ONLY), domain)
    time.sleep(2.0)  # the recorder has discovered nothing for a while
    late = spawn('late', publisher_args(300, 200, ['/late_topic']), domain)
    assert wait_exit(late) == 0
    assert stop(recorder) == 0
    assert xs_by_topic(bag) == {'/late_topic': list(range(300))}
    assert 'recording /late_topic [nav_msgs/msg/Odometry]' in recorder.log_path.read_text()


def test_second_type_on_a_topic_is_reported_not_mixed(spawn, tmp_path):
    domain = next_domain()
    bag = tmp_path / 'bag'
    recorder = spawn('recorder', recorder_args(bag, DATA_ONLY), domain)
    odom = spawn('odometry', publisher_args(300, 100, ['/mixed']), domain)
    wait_for_log(odom, 'PUBLISHING')
    twist = spawn('twist', publisher_args(2000, 100, ['/mixed'], '--twist', '--no-wait'), domain)
    warning = '/mixed: a publisher of type geometry_msgs/msg/Twist is on this topic'
    wait_for_log(recorder, warning, timeout=20)  # discovering a new process takes ~1-2 s here
    assert wait_exit(odom) == 0
    twist.kill()
    assert recorder.poll() is None, 'recorder died'
    assert stop(recorder) == 0
    log = recorder.log_path.read_text()
    assert log.count(warning) == 1 and 'Traceback' not in log
    msgs = independent_messages(bag / 'bag_0.mcap')
    assert {m.schema.name for m in msgs} == {'nav_msgs/msg/Odometry'}
    assert [m.ros_msg.pose.pose.position.x for m in msgs] == list(range(300))
    assert closing_line(recorder, '/mixed') == \
        '/mixed: 300 received, type geometry_msgs/msg/Twist not recorded'


def _udp_ports(proc, timeout=15.0):
    """Local UDP ports of a process once Fast DDS has opened its sockets."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        ports = {c.laddr.port for c in psutil.Process(proc.pid).net_connections(kind='udp')}
        if len(ports) >= 3:
            time.sleep(0.5)
            return {c.laddr.port for c in psutil.Process(proc.pid).net_connections(kind='udp')}
        time.sleep(0.1)
    raise AssertionError(f'{proc.args}: no DDS sockets within {timeout} s')


def discovery_ports(args, tmp_path, name, domain, discovery_range=None):
    """UDP ports of a process started with ROS_AUTOMATIC_DISCOVERY_RANGE unset (or set)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOCALHOST_ONLY')}
    env.update(ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')
    if discovery_range:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery_range
    with open(tmp_path / f'{name}.log', 'w') as log:
        proc = subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT)
        try:
            return _udp_ports(proc)
        finally:
            proc.kill()
            proc.wait(timeout=10)


def multicast_port(domain):
    """The RTPS multicast discovery port of a domain (PB 7400 + DG 250 * domain)."""
    return 7400 + 250 * domain


def test_standalone_recorder_defaults_to_localhost_discovery(tmp_path):
    """Unset range: no multicast discovery socket (localhost only); SUBNET, for contrast, has one."""
    domain = next_domain()
    args = recorder_args(tmp_path / 'bag')
    unset = discovery_ports(args, tmp_path, 'unset', domain)
    assert multicast_port(domain) not in unset, unset
    subnet = discovery_ports(recorder_args(tmp_path / 'bag2'), tmp_path, 'subnet', domain, 'SUBNET')
    assert multicast_port(domain) in subnet, subnet

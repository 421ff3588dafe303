"""The composed runner (``python -m diffbot_interception.nodes.composed``) takes the ROS
arguments every node process takes, and refuses an unknown node.

A real lockstep graph in one process over Fast DDS, its bag read back with mcap_ros2.  Not
in conftest's SERIAL group: lockstep (every step recorded whatever the machine's speed),
nothing timed.  Was in test_composed.py.
"""
import sys

import pytest
from mcap_ros2.reader import read_ros2_messages

from diffbot_interception.testing.rosgraph import wait_until

pytestmark = pytest.mark.timeout(150)


def test_composed_runner_honours_namespace_and_remaps(tmp_path):
    """The composed process takes the ROS arguments every node process takes."""
    from diffbot_interception.core.params import dump_config, load_config
    from diffbot_interception.testing.rosgraph import GraphProcess, next_domain
    params = tmp_path / 'params.yaml'
    dump_config(load_config(None, {'scenario.duration': 0.3, 'ros.wait_for_subscribers': 1,
                                   'ros.mode': 'lockstep'}), params)
    args = [sys.executable, '-m', 'diffbot_interception.nodes.composed', '--record',
            str(tmp_path / 'bag'), '--sim-time', '--ros-args', '--params-file', str(params),
            '-r', '__ns:=/robot1', '-r', 'tracking_error:=posture_error']
    with GraphProcess(args, next_domain(), log=tmp_path / 'composed.log') as proc:
        wait_until(lambda: proc.poll() is not None, 60, 'the composed graph to finish')
    assert proc.returncode == 0, (tmp_path / 'composed.log').read_text()
    topics = {m.channel.topic for m in read_ros2_messages(str(tmp_path / 'bag' / 'bag_0.mcap'))}
    assert {'/robot1/odom', '/robot1/cmd_vel', '/robot1/posture_error', '/robot1/clock'} <= topics
    assert not any(t.endswith('tracking_error') for t in topics)
    odom = [m for m in read_ros2_messages(str(tmp_path / 'bag' / 'bag_0.mcap'),
                                          topics=['/robot1/odom'])]
    assert len(odom) == 301  # every step of 0.3 s at 1 kHz, t = 0 included


def test_composed_runner_refuses_an_unknown_node(tmp_path):
    import subprocess
    proc = subprocess.run([sys.executable, '-m', 'diffbot_interception.nodes.composed',
                           '--nodes', 'plant,planner'], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "unknown node 'planner'" in proc.stderr and 'Traceback' not in proc.stderr

"""Driving a real robot (issue 10): the user's ROS environment, namespace, remaps and QoS
overrides, the rules in process and bringup's refusals (exit 2 before anything starts).

Not in conftest's SERIAL group: nothing here runs a graph or times anything.  Was in
test_robot_env.py (its graph tests stay there).
"""
import random
import subprocess
import sys

import pytest

from diffbot_interception.contract import ArgumentError, check_qos_override
from diffbot_interception.launch.rosenv import (
    normalise_namespace,
    parse_remap,
    resolve_environment,
    resolve_topic,
    ros_arguments,
)
from diffbot_interception.testing.rosgraph import graph_env, next_domain

BRINGUP = [sys.executable, '-m', 'diffbot_interception.launch.bringup']


# --- environment, namespace and remaps: the rules --------------------------------------

def test_environment_is_the_users_unless_overridden():
    env = {'ROS_DOMAIN_ID': '17', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}
    g = resolve_environment(env, private=True)
    assert (g.domain, g.discovery) == (17, 'SUBNET')
    assert 'from the environment' in g.describe()
    g = resolve_environment(env, domain_id=5, discovery_range='LOCALHOST', private=True)
    assert (g.domain, g.discovery) == (5, 'LOCALHOST')
    applied = g.apply(dict(env, OTHER='x'))
    assert applied['ROS_DOMAIN_ID'] == '5' and applied['OTHER'] == 'x'


def test_only_a_lockstep_simulation_takes_a_private_domain_and_only_when_nothing_is_set():
    rng = random.Random(3)
    sim = resolve_environment({}, private=True, rng=rng)
    assert 1 <= sim.domain <= 100 and 'private' in sim.describe()
    robot = resolve_environment({'ROS_DOMAIN_ID': ''}, private=False)
    assert robot.domain is None and 'ROS_DOMAIN_ID' not in robot.apply({'ROS_DOMAIN_ID': '9'})
    assert robot.discovery == 'LOCALHOST'  # nothing set: localhost-only discovery


@pytest.mark.parametrize('env, kwargs, names', [
    ({'ROS_DOMAIN_ID': 'seven'}, {}, 'ROS_DOMAIN_ID'),
    ({'ROS_DOMAIN_ID': '500'}, {}, 'ROS_DOMAIN_ID'),
    ({}, {'domain_id': -1}, '--domain-id'),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'localhost'}, {}, 'ROS_AUTOMATIC_DISCOVERY_RANGE'),
])
def test_bad_environment_is_named(env, kwargs, names):
    with pytest.raises(ArgumentError, match=names):
        resolve_environment(env, **kwargs)


def test_namespace_and_remaps_become_ros_arguments_and_resolve_as_rcl_does():
    ns = normalise_namespace('robot2')
    remaps = [parse_remap('cmd_vel:=/diffbot_base_controller/cmd_vel'), parse_remap('odom:=wheel_odom')]
    assert ros_arguments(ns, remaps) == ['-r', '__ns:=/robot2', '-r',
                                         'cmd_vel:=/diffbot_base_controller/cmd_vel',
                                         '-r', 'odom:=wheel_odom']
    assert resolve_topic('cmd_vel', ns, remaps) == '/diffbot_base_controller/cmd_vel'
    assert resolve_topic('odom', ns, remaps) == '/robot2/wheel_odom'
    assert resolve_topic('reference', ns, remaps) == '/robot2/reference'
    assert resolve_topic('odom', '/', [parse_remap('/robot2/odom:=/x')]) == '/odom'
    assert ros_arguments('/', []) == []


def test_qos_overrides_are_checked_against_what_the_nodes_take():
    check_qos_override('qos_overrides./odom.subscription.reliability', 'best_effort', {'/odom'})
    check_qos_override('qos_overrides./robot2/odom.subscription.depth', 5)
    for name, value, why in (('qos_overrides./odom.subscription.durability', 'volatile', 'only'),
                             ('qos_overrides.odom.subscription.depth', 5, 'expected'),
                             ('qos_overrides./odom.subscriber.depth', 5, 'expected'),
                             ('qos_overrides./odom.subscription.depth', '5', 'integer'),
                             ('qos_overrides./odom.subscription.history', 'all', 'keep_all')):
        with pytest.raises(ArgumentError, match=why):
            check_qos_override(name, value)
    with pytest.raises(ArgumentError, match='no topic /odm'):
        check_qos_override('qos_overrides./odm.subscription.depth', 5, {'/odom'})


@pytest.mark.parametrize('args, key', [
    (['--remap', 'cmd_vel'], '--remap'),
    (['--remap', 'cmd vel:=/x'], '--remap'),
    (['--remap', '__ns:=/x'], '--namespace'),
    (['--namespace', '/a//b'], '--namespace'),
    (['--namespace', '2robot'], '--namespace'),
])
def test_malformed_remap_or_namespace_exits_2_with_one_line(tmp_path, args, key):
    out = tmp_path / 'run'
    proc = subprocess.run([*BRINGUP, '--out', str(out), '--no-plant', *args], capture_output=True,
                          text=True, timeout=60, env=graph_env(next_domain()))
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and 'Traceback' not in proc.stderr, proc.stderr
    assert not out.exists()  # nothing was started

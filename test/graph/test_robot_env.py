"""Driving a real robot (issue 10): the user's ROS environment, remaps and namespaces,
no orphans, the robot profile.

Graph tests run real bringup processes over Fast DDS against stand-in drivers
(:mod:`standin`: a first-order lag with limits, not our plant); in conftest's SERIAL group
(the robots must track in wall time).  The rules (environment, namespace, remaps, QoS
overrides) and bringup's refusals of them, which time nothing, are in
test_robot_env_rules.py.
"""
import math
import signal
import sys
import time

import psutil
import pytest
from geometry_msgs.msg import TwistStamped
from mcap_ros2.reader import read_ros2_messages

from diffbot_interception.core.params import load_config
from diffbot_interception.testing.rosgraph import Listener, next_domain, node_pids, start_bringup
from diffbot_interception.testing.standin import LagDriver

BRINGUP = [sys.executable, '-m', 'diffbot_interception.launch.bringup']


# --- the graph ---------------------------------------------------------------------------

def _wait_file(path, lis, timeout=60.0):
    end = time.monotonic() + timeout
    while not path.exists() and time.monotonic() < end:
        lis.spin_for(0.1)
    assert path.exists(), f'{path} never appeared'


def test_bringup_and_a_node_alone_honour_the_exported_domain(tmp_path, spawn):
    """No --domain-id: ROS_DOMAIN_ID of the environment, as every ROS tutorial exports it.
    bringup --no-plant also warns that no command limits are set."""
    domain = next_domain()
    lis = Listener(domain)
    driver = LagDriver(lis.node, pose=(6.0, 2.0, math.pi), v_max=8.0, w_max=20.0, a_max=50.0,
                       alpha_max=400.0, tau=0.03, rate=100.0)
    out = tmp_path / 'run'
    proc = spawn('bringup', [*BRINGUP, '--out', str(out), '--no-plant', '--no-record',
                             '--duration', '3', '--startup-delay', '4', '--strategy', 'reference',
                             '--set', 'scenario.dt_control=0.01'], domain)
    try:
        assert lis.spin_for(60.0, until=lambda: proc.poll() is not None), \
            'bringup did not end: ' + proc.log_path.read_text()
        assert proc.wait(timeout=30) == 0, proc.log_path.read_text()
        text = proc.log_path.read_text()
        assert f'ROS_DOMAIN_ID={domain} (from the environment)' in text, text
        warning = next(ln for ln in text.splitlines() if 'no command limits' in ln)
        assert all(k in warning for k in ('limits.v_max', 'limits.w_max', 'limits.a_max',
                                          'limits.alpha_max'))
        assert any(v != 0.0 for _, v, _ in driver.cmds), 'the driver in the domain got no command'
        # a node started alone: realtime by default, in the exported domain
        cmds = []
        lis.node.create_subscription(TwistStamped, 'cmd_vel', lambda m: cmds.append(m), 10)
        # its stale-input zeros last for ros.stale_zero_duration (1 s by default), then it
        # is silent: long enough here that this listener's discovery of it may take a while
        node = spawn('controller', [sys.executable, '-m',
                                    'diffbot_interception.nodes.controller_node', '--ros-args',
                                    '-p', 'ros.stale_zero_duration:=30.0'], domain)
        assert lis.spin_for(30.0, until=lambda: len(cmds) >= 3), \
            'fewer than 3 commands: ' + node.log_path.read_text()
        assert cmds, node.log_path.read_text()
        assert 'controller: realtime mode' in node.log_path.read_text()
        node.send_signal(signal.SIGINT)
        assert node.wait(timeout=15) == 0
    finally:
        lis.close()


def _bag_topics(bag):
    return {m.channel.topic for m in read_ros2_messages(str(bag / 'bag_0.mcap'))}


def test_two_robots_in_one_domain_remapped_and_namespaced(tmp_path, repo_root):
    """One bringup reaches a ros2_control-style driver under its own names (TwistStamped),
    one runs namespaced against a Twist driver; both track, neither hears the other."""
    domain = next_domain()
    profile = str(repo_root / 'config' / 'real_robot.yaml')
    common = ['--no-plant', '--config', profile, '--duration', '8']
    lis = Listener(domain)
    a = LagDriver(lis.node, cmd_topic='/diffbot_base_controller/cmd_vel',
                  odom_topic='/diffbot_base_controller/odom', error_topic='/tracking_error')
    b = LagDriver(lis.node, cmd_topic='/robot2/cmd_vel', odom_topic='/robot2/odom', stamped=False,
                  error_topic='/robot2/tracking_error')
    out_a, out_b = tmp_path / 'a', tmp_path / 'b'
    pa = start_bringup(out_a, *common, '--remap', 'cmd_vel:=/diffbot_base_controller/cmd_vel',
                       '--remap', 'odom:=/diffbot_base_controller/odom', domain=domain)
    pb = start_bringup(out_b, *common, '--namespace', 'robot2', '--set',
                       'ros.cmd_vel_stamped=false', domain=domain)
    try:
        _wait_file(out_a / 'params.yaml', lis)
        t0 = load_config(out_a / 'params.yaml').ros.start_time
        lis.spin_for(t0 + 2.0 - time.time())
        count = lis.node.count_publishers
        assert count('/diffbot_base_controller/cmd_vel') == 1 and count('/robot2/cmd_vel') == 1
        assert count('/cmd_vel') == 0 and count('/tracking_error') == 1
        assert count('/reference') == 1 and count('/robot2/reference') == 1
        assert lis.spin_for(60.0, until=lambda: pa.poll() is not None and pb.poll() is not None), \
            'the two bringups did not end'
        ra, rb = pa.communicate(timeout=60), pb.communicate(timeout=60)
    finally:
        for p in (pa, pb):
            if p.poll() is None:
                p.kill()
        lis.close()
    assert pa.returncode == 0 and pb.returncode == 0, (ra, rb)
    assert 'no command limits' not in ra[1] + rb[1]  # the profile sets them
    for drv in (a, b):
        late = [abs(x) + abs(y) for t, x, y in drv.errors if t0 + 6.0 <= t]
        assert late and max(late) < 0.1, 'a robot did not track'
        assert max(abs(v) for _, v, _ in drv.cmds) <= 0.5 + 1e-9  # the profile's v_max
    ta, tb = _bag_topics(out_a / 'bag'), _bag_topics(out_b / 'bag')
    assert '/diffbot_base_controller/cmd_vel' in ta and not any(t.startswith('/robot2') for t in ta)
    assert '/robot2/cmd_vel' in tb and all(t.startswith('/robot2/') for t in tb), tb
    for out in (out_a, out_b):  # the report found the remapped / namespaced topics
        assert (out / 'metrics.json').exists()


def _running(p) -> bool:
    """True while ``p`` runs (a zombie waiting for its reaper has ended)."""
    try:
        return p.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


@pytest.mark.parametrize('layout, names', [
    ([], {'recorder', 'reference', 'error_transform', 'controller'})])  # default: --processes
def test_no_orphans_when_bringup_is_killed(tmp_path, layout, names):
    """SIGKILL of bringup during a --no-plant run: every node ends by itself, the
    controller's last word to the driver is zero; no nonzero command more than 1 s
    later, no process left after 3 s (the watch ends as soon as every node has, its last
    messages heard 0.3 s after: nothing is left to send one)."""
    domain = next_domain()
    lis = Listener(domain)
    driver = LagDriver(lis.node, v_max=8.0, w_max=20.0, a_max=50.0, alpha_max=400.0, tau=0.03,
                       pose=(6.0, 2.0, math.pi), rate=100.0)
    out = tmp_path / 'run'
    proc = start_bringup(out, '--no-plant', *layout, '--duration', '60', '--startup-delay', '4',
                         '--strategy', 'reference', '--set', 'scenario.dt_control=0.01',
                         domain=domain)
    children = {}
    try:
        _wait_file(out / 'params.yaml', lis)
        t0 = load_config(out / 'params.yaml').ros.start_time
        lis.spin_for(t0 + 1.5 - time.time())
        # the robot being driven (under load the --processes nodes come up as late as t = 0:
        # at load 4-5 two runs in three were not driving yet at t = 1.5 s)
        driven = lambda: any(v != 0.0 for _, v, _ in driver.cmds[-20:])  # noqa: E731
        lis.spin_for(15.0, until=driven)
        children = node_pids(proc)
        assert names <= set(children), children
        assert driven(), 'the robot was not being driven'
        proc.kill()
        t_kill, ended = time.time(), {}
        while time.time() < t_kill + 3.0 and len(ended) < len(children):
            lis.spin_for(0.02)
            ended.update({n: time.time() - t_kill for n, p in children.items()
                          if n not in ended and not _running(p)})
        lis.spin_for(0.3)  # every node gone (or 3 s up): what they sent last arrives
        alive = [p for p in children.values() if _running(p)]
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        lis.close()
        for p in children.values():
            if _running(p):
                p.kill()
    assert not alive, f'still running 3 s after bringup died: {alive}'
    print('ended after bringup died [s]:', {n: round(t, 2) for n, t in ended.items()})
    # the recorder may drain for up to 2 s while the driver goes on publishing; the others end
    # in about a second (0.6-1.0 s alone, 0.98-1.21 s in a clean-clone run: four stopping at once on
    # 2 cores), their last command the zero, which the check below holds to 1 s
    assert all(t <= 1.5 for n, t in ended.items() if n != 'recorder'), ended
    late = [c for c in driver.cmds if c[0] > t_kill + 1.0]
    assert all(v == 0.0 and w == 0.0 for _, v, w in late), late[:5]
    after = [c for c in driver.cmds if c[0] > t_kill]
    assert after and after[-1][1:] == (0.0, 0.0), 'no final zero reached the driver'
    assert 'final zero command sent' in (out / 'logs' / 'controller.log').read_text()

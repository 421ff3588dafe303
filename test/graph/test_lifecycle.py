"""Managed nodes (issue 21 item 3): the lifecycle_msgs services of the nodes a robot runs.

Real processes over Fast DDS, each test in a domain of its own: a lone controller fed by the
test, bringup --no-plant --lifecycle unconfigured with a stand-in driver (LagDriver: a
unicycle whose v and omega follow the command through a first-order lag of its own), and the
transitions sent by ``python -m diffbot_interception.launch.lifecycle_manager`` (the standard
ChangeState / GetState services, as Nav2's lifecycle manager calls them).
"""
import signal
import subprocess
import sys
import time

import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry

from diffbot_interception.core.params import dump_config, load_config
from diffbot_interception.testing.graph import GraphProcess, start_bringup
from diffbot_interception.testing.rosgraph import Listener, next_domain
from diffbot_interception.testing.standin import LagDriver, error_msg, odom_msg

MANAGER = [sys.executable, '-m', 'diffbot_interception.launch.lifecycle_manager']
#: a controller whose zero command cannot be sent: its deactivation raises
BROKEN = '''
from diffbot_interception.nodes.controller_node import ControllerNode
from diffbot_interception.nodes.process import run_node

class Broken(ControllerNode):
    def stop_outputs(self):
        raise RuntimeError('driver link down')

raise SystemExit(run_node(Broken))
'''


class Feeder:
    """The test side of a lone controller: its inputs at 50 Hz, /cmd_vel recorded."""

    def __init__(self, domain):
        self.domain, self.lis, self.cmds = domain, Listener(domain), []
        self.lis.node.create_subscription(TwistStamped, 'cmd_vel', lambda m: self.cmds.append(
            (time.monotonic(), m.twist.linear.x, m.twist.angular.z)), 100)
        self.err = self.lis.node.create_publisher(PoseStamped, 'tracking_error', 100)
        self.ref = self.lis.node.create_publisher(Odometry, 'reference', 100)

    def feed(self, seconds, until=None) -> bool:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            t = time.time()
            self.ref.publish(odom_msg(t, v=0.3, w=0.6))
            self.err.publish(error_msg(t, 0.2, 0.05, 0.02))
            self.lis.spin_for(0.02)
            if until is not None and until():
                return True
        return False

    def since(self, t0):
        return [c for c in self.cmds if c[0] >= t0]


def manage(domain, pump, *commands, nodes='controller'):
    """Run the lifecycle manager while ``pump(seconds)`` keeps the test's graph going;
    returns (exit code, its output)."""
    proc = GraphProcess([*MANAGER, *commands, '--nodes', nodes, '--timeout', '30'], domain,
                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    end = time.monotonic() + 60.0
    while proc.poll() is None and time.monotonic() < end:
        pump(0.1)
    out = proc.communicate(timeout=30)[0]
    return proc.returncode, out


@pytest.fixture
def feeder():
    f = Feeder(next_domain())
    yield f
    f.lis.close()


def _controller(spawn, tmp_path, feeder, module='diffbot_interception.nodes.controller_node'):
    params = tmp_path / 'controller.yaml'
    dump_config(load_config(None, {'ros.mode': 'realtime', 'strategy.name': 'reference',
                                   'ros.input_timeout': 0.2, 'ros.stale_zero_duration': 1.0}), params)
    return spawn('controller', [sys.executable, '-m', module, '--ros-args', '--params-file',
                                str(params), '-p', 'autostart:=false'], feeder.domain)


def test_a_lone_controller_through_its_lifecycle(spawn, tmp_path, feeder):
    proc = _controller(spawn, tmp_path, feeder)
    code, out = manage(feeder.domain, feeder.feed, 'state')   # waits for its services
    assert code == 0 and 'controller: unconfigured' in out, out
    feeder.feed(1.5)
    assert not feeder.cmds, 'unconfigured, yet commands on cmd_vel'
    code, out = manage(feeder.domain, feeder.feed, 'configure')
    assert code == 0 and 'configure: unconfigured -> inactive' in out, out
    t = time.monotonic()
    feeder.feed(1.5)
    assert not feeder.since(t), 'inactive, yet commands on cmd_vel'
    # activate: commands flow
    code, out = manage(feeder.domain, feeder.feed, 'activate')
    assert code == 0 and 'activate: inactive -> active' in out, out
    assert feeder.feed(10.0, until=lambda: any(v != 0.0 for _, v, _ in feeder.cmds)), proc.log_path.read_text()
    # deactivate while the inputs keep coming: exactly one zero, then silence
    t_deactivate = time.monotonic()
    code, out = manage(feeder.domain, feeder.feed, 'deactivate')
    assert code == 0 and 'deactivate: active -> inactive' in out, out
    t_done = time.monotonic()
    feeder.feed(2.5)   # beyond the watchdog's ros.stale_zero_duration
    after = feeder.since(t_deactivate)
    moving = [c for c in after if c[1] != 0.0]
    last_moving = moving[-1][0] if moving else t_deactivate
    tail = [c for c in after if c[0] > last_moving]
    assert [c[1:] for c in tail] == [(0.0, 0.0)], f'after deactivate: {tail[:5]} ({len(tail)})'
    assert tail[0][0] <= t_done + 0.5, 'the zero came after the deactivation was answered'
    # activate again: commands again
    t = time.monotonic()
    code, out = manage(feeder.domain, feeder.feed, 'activate')
    assert code == 0, out
    assert feeder.feed(10.0, until=lambda: any(v != 0.0 for _, v, _ in feeder.since(t)))
    # deactivate, cleanup, shutdown: answered; finalized sends nothing
    code, out = manage(feeder.domain, feeder.feed, 'deactivate', 'cleanup', 'shutdown')
    assert code == 0, out
    assert 'cleanup: inactive -> unconfigured' in out and 'shutdown: unconfigured -> finalized' in out
    t = time.monotonic()
    feeder.feed(1.5)
    assert not feeder.since(t), 'finalized, yet commands on cmd_vel'
    log = proc.log_path.read_text()
    for name in ('configure', 'activate', 'deactivate', 'cleanup', 'shutdown from unconfigured'):
        assert f'lifecycle: {name} done' in log, log
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10) == 0, log
    assert not feeder.since(t), 'a final zero from a finalized controller'


def test_a_refused_and_a_failing_transition_are_logged(spawn, tmp_path, feeder):
    script = tmp_path / 'broken_controller.py'
    script.write_text(BROKEN)
    params = tmp_path / 'controller.yaml'
    dump_config(load_config(None, {'ros.mode': 'realtime', 'strategy.name': 'reference'}), params)
    proc = spawn('controller', [sys.executable, str(script), '--ros-args', '--params-file',
                                str(params), '-p', 'autostart:=false'], feeder.domain)
    # a transition the state does not have: refused, logged, the node goes on
    code, out = manage(feeder.domain, feeder.feed, 'activate')
    assert code == 1 and 'activate failed' in out, out
    assert proc.poll() is None, proc.log_path.read_text()
    code, out = manage(feeder.domain, feeder.feed, 'startup')
    assert code == 0, out
    assert feeder.feed(10.0, until=lambda: any(v != 0.0 for _, v, _ in feeder.cmds))
    # a transition callback that raises: logged with its error, the node ends unconfigured
    code, out = manage(feeder.domain, feeder.feed, 'deactivate')
    assert code == 1 and 'deactivate failed' in out and 'controller: unconfigured' in out, out
    t = time.monotonic()
    feeder.feed(1.5)
    assert not feeder.since(t), 'after the failed deactivation, commands on cmd_vel'
    log = proc.log_path.read_text()
    assert 'lifecycle: deactivate failed: RuntimeError: driver link down' in log, log
    assert "transition 'activate' from state 'unconfigured' refused" in log, log
    assert 'error processing after a failed transition from active' in log, log
    assert proc.poll() is None, log


def test_bringup_left_unconfigured_waits_for_a_manager(tmp_path):
    domain, run = next_domain(), tmp_path / 'run'
    lis = Listener(domain, 'stand_in_driver')
    driver = LagDriver(lis.node)
    odoms = []
    lis.node.create_subscription(Odometry, 'odom', lambda m: odoms.append(time.monotonic()), 100)
    proc = start_bringup(run, '--no-plant', '--lifecycle', 'unconfigured', '--no-record',
                         '--duration', '120', '--startup-delay', '1', '--controller', 'kanayama',
                         '--strategy', 'reference', '--set', 'scenario.anchor=robot',
                         'limits.v_max=0.5', 'limits.w_max=2.0', 'limits.a_max=1.0',
                         'limits.alpha_max=4.0', domain=domain)
    nodes = 'reference,error_transform,controller'
    try:
        code, out = manage(domain, lis.spin_for, 'state', nodes=nodes)
        assert code == 0 and out.count(': unconfigured') == 3, out
        lis.spin_for(3.0)
        assert not driver.cmds, 'unconfigured nodes, yet commands on cmd_vel'
        code, out = manage(domain, lis.spin_for, 'startup', nodes=nodes)
        assert code == 0 and out.count(': active') == 3, out
        assert lis.spin_for(15.0, lambda: driver.robot.v.y > 0.1), 'the robot did not move'
        t_deactivate = time.time()   # the driver's clock
        code, out = manage(domain, lis.spin_for, 'deactivate', nodes=nodes)
        assert code == 0 and out.count(': inactive') == 3, out
        n_odom = len(odoms)
        lis.spin_for(2.5)
        assert len(odoms) > n_odom + 50, 'the driver\'s odometry stopped'
        after = [c for c in driver.cmds if c[0] >= t_deactivate]
        moving = [k for k, c in enumerate(after) if c[1:] != (0.0, 0.0)]
        tail = after[moving[-1] + 1:] if moving else after
        assert [c[1:] for c in tail] == [(0.0, 0.0)], f'after deactivate: {tail[:5]} ({len(tail)})'
        n = len(driver.cmds)
        code, out = manage(domain, lis.spin_for, 'activate', nodes=nodes)
        assert code == 0, out
        assert lis.spin_for(10.0, lambda: any(c[1] != 0.0 for c in driver.cmds[n:])), \
            'no commands after activating again'
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        lis.close()
    assert proc.returncode == 130, err + out


def test_bringup_refuses_unconfigured_where_nodes_are_not_managed(tmp_path):
    from diffbot_interception.launch.bringup import main
    assert main(['--lifecycle', 'unconfigured', '--out', str(tmp_path / 'a')]) == 2   # lockstep
    assert main(['--lifecycle', 'unconfigured', '--mode', 'realtime', '--out',
                 str(tmp_path / 'b')]) == 2   # composed

"""bringup --chain: the nodes in one process, the recorder apart.

Real graphs over Fast DDS beside the stand-in driver of :mod:`diffbot_interception.testing.standin`
(its own lag dynamics) on a test node.  A fault is injected into the error transform by
test_composed's ``sitecustomize`` (a core function it calls on each /odom raises at a given
call): the run must end with exit 1 naming that node, the controller's final zero must reach
the driver, and the recorder, in its own process, must finalise the bag.
"""
import math
import time

import pytest
from mcap_ros2.reader import read_ros2_messages
from test_composed import fault_env

from diffbot_interception.core.params import load_config
from diffbot_interception.testing.listener import Listener
from diffbot_interception.testing.rosgraph import gone, next_domain, start_bringup
from diffbot_interception.testing.standin import LagDriver

pytestmark = pytest.mark.timeout(150)
#: a core function the error transform calls on each /odom (realtime), bound at import
AIM = 'diffbot_interception.core.transform.tracking_error_aim'
AFTER = 200  # calls: 1 s of 100 Hz tracking after the first /odom is answered


def _wait_file(path, lis, timeout=60.0) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        assert time.monotonic() < end, f'no {path} within {timeout:g} s'
        lis.spin_for(0.1)


def test_a_failing_chain_node_ends_the_run_naming_it_and_the_robot_gets_zero(tmp_path):
    domain, out = next_domain(), tmp_path / 'run'
    lis = Listener(domain)
    driver = LagDriver(lis.node, pose=(6.0, 2.0, math.pi), v_max=8.0, w_max=20.0, a_max=50.0,
                       alpha_max=400.0, tau=0.03, rate=100.0)
    try:
        with start_bringup(out, '--no-plant', '--chain', '--duration', '30', '--startup-delay', '4',
                           '--strategy', 'reference', '--set', 'scenario.dt_control=0.01',
                           domain=domain, env=fault_env(tmp_path, f'{AIM}:raise:{AFTER}')) as proc:
            _wait_file(out / 'params.yaml', lis)
            t0 = load_config(out / 'params.yaml').ros.start_time
            lis.spin_for(t0 + 0.5 - time.time())
            nodes = proc.nodes()
            assert set(nodes) == {'recorder', 'composed'}, nodes  # the default with --no-plant
            lis.spin_for(60.0, until=lambda: proc.poll() is not None)
            stdout, err = proc.communicate(timeout=30)
            assert gone(nodes.values(), timeout=1.0)
    finally:
        lis.close()
    assert proc.returncode == 1, err
    assert "node 'error_transform' failed: RuntimeError: injected fault" in err, err
    assert 'chain composed, recorder apart' in stdout, stdout
    moving = [c for c in driver.cmds if c[1] != 0.0 or c[2] != 0.0]
    assert moving, 'the robot was never driven'
    last = driver.cmds[-1]
    assert (last[1], last[2]) == (0.0, 0.0), f'the last command to the robot was {last}'
    assert (out / 'bag' / 'metadata.yaml').exists(), 'the recorder did not finalise the bag'
    twists = [m.ros_msg.twist for m in read_ros2_messages(str(out / 'bag' / 'bag_0.mcap'),
                                                          topics=['/cmd_vel'])]
    assert len(twists) >= AFTER // 2 and (twists[-1].linear.x, twists[-1].angular.z) == (0.0, 0.0)

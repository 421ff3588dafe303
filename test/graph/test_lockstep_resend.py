"""Re-sent lockstep steps are harmless (issue 16 item 1), for both command types.

Real bringup processes over Fast DDS; bags read back with mcap_ros2.  Not in the serial
group (test/conftest.py SERIAL): nothing here is a wall-time figure; the graph is lockstep
(its result does not depend on how fast the machine is) and a loaded machine only adds
pauses and re-sends.  Was in test_lockstep_hardening.py.
"""
import os
import re
import signal
import time

import pytest

from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.testing.bags import assert_every_step, assert_states_equal, odom_states
from diffbot_interception.testing.rosgraph import node_pids, start_bringup, wait_for_logs

LIMITS = ('limits.v_max=6.0', 'limits.w_max=20.0', 'limits.a_max=400.0', 'limits.alpha_max=4000.0')


def _published(log, topic):
    match = re.search(rf'published: .*\b{topic}=(\d+)', log.read_text())
    assert match, log.read_text()
    return int(match.group(1))


def _pause_repeatedly(pid, until, pause=0.03, gap=0.1):
    """SIGSTOP / SIGCONT ``pid`` every ``gap`` s for ``pause`` s until ``until()``."""
    paused = 0
    try:
        while not until():
            os.kill(pid, signal.SIGSTOP)
            time.sleep(pause)
            os.kill(pid, signal.SIGCONT)
            paused += 1
            time.sleep(gap)
    except ProcessLookupError:
        pass
    finally:
        try:
            os.kill(pid, signal.SIGCONT)
        except ProcessLookupError:
            pass
    return paused


@pytest.mark.parametrize('stamped', [False, True], ids=['Twist', 'TwistStamped'])
def test_resent_steps_are_harmless_for_both_command_types(tmp_path, stamped):
    """The controller is paused again and again while the plant re-sends every 10 ms:
    the graph still equals the offline simulator (command limits on, so that a command
    computed twice or out of order would also show)."""
    out = tmp_path / 'run'
    proc = start_bringup(out, '--processes', '--duration', '3', '--strategy', 'reference', '--set',
                         f'ros.cmd_vel_stamped={str(stamped).lower()}', 'ros.lockstep_resend=0.01',
                         *LIMITS)
    try:
        wait_for_logs(out, ['controller'])
        deadline = time.monotonic() + 30
        while 'controller' not in node_pids(proc) and time.monotonic() < deadline:
            time.sleep(0.05)
        pid = node_pids(proc)['controller'].pid
        pauses = _pause_repeatedly(pid, lambda: proc.poll() is not None)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    cfg = load_config(out / 'params.yaml')
    sim = simulate(cfg)
    steps = len(sim.t)
    resent = _published(out / 'logs' / 'plant.log', 'odom') - steps
    assert pauses > 10 and resent > 10, (pauses, resent)  # re-sends did happen
    stamps, odom = odom_states(out / 'bag')
    assert_every_step(stamps, cfg.scenario.dt_control, steps)
    assert_states_equal(odom, sim.state[0])

"""tools.bag_metrics.align warns of a realtime run whose first command came late: the
reference ran on without the robot (the clean-clone CI failure of issue 22's deploy test)."""
import numpy as np
import pytest

from diffbot_interception.core.params import default_config_path, load_config
from diffbot_interception.tools.bag_metrics import align

T0 = 1_000_000_000_000  # [ns] scenario t = 0 (ros.start_time 1000 s)


def series(first_command_s, t0=T0, dt=0.02, duration=2.0):
    """Synthetic decoded topics from ``t0`` [ns] (scenario t = 0): robot and reference
    moving, commands from ``first_command_s`` after t = 0 (zeros of the stale watchdog before)."""
    t = t0 + (np.arange(0.0, duration, dt) * 1e9).astype(np.int64)
    moving = np.zeros((len(t), 5))
    moving[:, 3] = 0.2
    cmd = np.zeros((len(t), 2))
    cmd[t >= t0 + int(first_command_s * 1e9), 0] = 0.2
    empty = (np.zeros(0, np.int64), np.zeros((0, 4)))
    return {'/odom': (t, moving.copy()), '/reference': (t, moving), '/cmd_vel': (t, cmd),
            '/tracking_error': (t, np.zeros((len(t), 3))), '/wheel_states': empty,
            'plans': [], 'paths': []}


def config(mode='realtime'):
    return load_config(default_config_path(), {'ros.mode': mode, 'ros.start_time': 1000.0,
                                               'scenario.duration': 2.0})


@pytest.mark.parametrize('first, warned', [(0.0, False), (0.2, False), (0.6, True)])
def test_a_late_first_command_is_warned_of_in_realtime(first, warned):
    text = [w for w in align(series(first), config())['warnings'] if 'first command' in w]
    assert bool(text) == warned, text
    if warned:
        assert '0.600 s after scenario t = 0' in text[0] and '--startup-delay' in text[0]


def test_lockstep_is_not_warned_of():  # its first command is the first step's by construction
    assert not [w for w in align(series(0.6, t0=0), config('lockstep'))['warnings']
                if 'first command' in w]

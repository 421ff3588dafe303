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


def _late_start(series_, seconds_late):
    """The same topics with /reference and /tracking_error starting ``seconds_late`` after t = 0."""
    out = dict(series_)
    for topic in ('/reference', '/tracking_error'):
        t, v = series_[topic]
        keep = t >= T0 + int(seconds_late * 1e9)
        out[topic] = (t[keep], v[keep])
    return out


@pytest.mark.parametrize('late, warned', [(0.02, False), (0.06, False), (0.5, True)])
def test_a_bag_that_starts_late_is_warned_of_but_not_the_chains_first_sample(late, warned):
    """The chain's first answer comes a sample or two after t = 0 (22 ms on a 100 Hz deploy
    was warned of as a late bag); half a second is a recorder that subscribed late."""
    text = [w for w in align(_late_start(series(0.0), late), config())['warnings']
            if 'the bag starts' in w]
    assert bool(text) == warned, text

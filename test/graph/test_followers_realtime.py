"""A path follower in a realtime graph (issue 24 item 1): RPP with the plant, wall clock.

A real bringup (``--mode realtime --processes``, Fast DDS, a domain of its own); the bag read
back with mcap_ros2.  The slow circle of test_followers_graph (radius 1 m at 0.4 m/s, the
robot on it, limits acting); in realtime the controller commands on each fresh /odom
(100 Hz here).  The cross-track bound is test_followers_graph's (0.1 m, reasoned there);
timing-sensitive (a late command is a drift): in conftest's SERIAL group.
"""
import numpy as np
import pytest
from test_followers_graph import BOUND, CIRCLE, LIMITS, _sets, cross_track

from diffbot_interception.testing.bags import odom_states, stamped_commands
from diffbot_interception.testing.rosgraph import run_bringup

pytestmark = pytest.mark.timeout(180)


def test_rpp_follows_the_circle_in_realtime_within_the_limits(tmp_path):
    out = tmp_path / 'run'
    proc = run_bringup(out, '--mode', 'realtime', '--processes', '--no-figures', '--controller', 'rpp',
                       '--duration', 4.0, *_sets({**CIRCLE, **LIMITS, 'scenario.dt_control': 0.01}))
    assert proc.returncode == 0, proc.stderr + proc.stdout
    stamps, odom = odom_states(out / 'bag')
    assert len(stamps) > 300, f'{len(stamps)} /odom recorded in 4 s at 100 Hz'
    err = cross_track(odom)
    assert err.max() < BOUND, f'cross-track {err.max():.3f} m at sample {err.argmax()}'
    travelled = np.hypot(*np.diff(odom[:, :2], axis=0).T).sum()
    assert travelled > 1.0, f'the robot drove only {travelled:.2f} m in 4 s'
    cmds = stamped_commands(out / 'bag')
    vw = np.array([cmds[t] for t in sorted(cmds)])
    assert np.isfinite(vw).all()
    assert np.abs(vw[:, 0]).max() <= 0.45 + 1e-12 and np.abs(vw[:, 1]).max() <= 0.8 + 1e-12
    # a command per fresh /odom (the stale-input zeros after the plant stops come on top)
    assert len(cmds) >= 0.9 * len(stamps) and (vw[:, 0] > 0.0).sum() > 200, (len(cmds), len(stamps))
    log = (out / 'logs' / 'controller.log').read_text()
    assert 'follower rpp: following' in log, log

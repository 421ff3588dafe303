"""bringup refuses what a standing session (``--no-plant --standing``) cannot be: exit 2,
the reason on stderr, nothing started.

Not in conftest's SERIAL group: bringup stops at its arguments, nothing is timed.  Was in
test_standing.py (skipped likewise where nav2_msgs' FollowPath is not available).
"""
import pytest

from diffbot_interception.nav2_interfaces import follow_path

FP = follow_path()
pytestmark = pytest.mark.skipif(not FP, reason=FP.reason)


@pytest.mark.parametrize('extra, says', [
    (('--standing', '--set', 'scenario.trajectory=path'), 'needs --no-plant'),
    (('--standing', '--no-plant', '--duration', '5', '--set', 'scenario.trajectory=path'),
     'leave out --duration'),
    (('--standing', '--no-plant'), 'scenario.trajectory'),
])
def test_bringup_refuses_what_a_standing_session_cannot_be(tmp_path, extra, says):
    from diffbot_interception.testing.rosgraph import run_bringup
    proc = run_bringup(tmp_path / 'run', *extra, timeout=60.0)
    assert proc.returncode == 2 and says in proc.stderr, proc.stderr
    assert not (tmp_path / 'run' / 'params.yaml').exists()

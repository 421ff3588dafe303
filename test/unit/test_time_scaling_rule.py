"""core.time_scaling against hand-derived cases (issue 21 item 4)."""
import math

import pytest

from diffbot_interception.core.params import ConfigError, load_config
from diffbot_interception.core.time_scaling import PLAN_EVERY_NS, TimeScaling, along_lag, progress_rate

MS = 1_000_000  # [ns]


def test_the_lag_is_the_reference_lead_along_its_own_heading():
    # reference at (1, 1) heading +y; robot at (0, 0): 1 m ahead along y, 1 m aside
    assert along_lag(0.0, 0.0, 1.0, 1.0, math.pi / 2) == pytest.approx(1.0)
    assert along_lag(0.0, 2.0, 1.0, 1.0, math.pi / 2) == pytest.approx(-1.0)  # robot ahead
    assert along_lag(0.0, 0.0, 3.0, 0.0, 0.0) == pytest.approx(3.0)


def test_the_rate_is_one_below_lag_slow_zero_beyond_lag_stop_linear_between():
    assert progress_rate(-0.5, 0.01, 0.11) == 1.0
    assert progress_rate(0.01, 0.01, 0.11) == 1.0
    assert progress_rate(0.06, 0.01, 0.11) == pytest.approx(0.5)
    assert progress_rate(0.085, 0.01, 0.11) == pytest.approx(0.25)
    assert progress_rate(0.11, 0.01, 0.11) == 0.0
    assert progress_rate(5.0, 0.01, 0.11) == 0.0


def test_a_held_robot_stops_the_reference_and_the_time_resumes_at_its_rate():
    """Robot held at the origin; the reference on +x.  At a lead of 0.06 m (rate 0.5) the
    next 20 ms advance the reference's time by 10 ms; at 0.2 m (rate 0) by nothing."""
    s = TimeScaling(0.01, 0.11)
    assert s.step(0, (0.0, 0.0), lambda t: (0.06, 0.0, 0.0)) == (False, (0.06, 0.0, 0.0))  # nothing moved yet
    assert s.rate == pytest.approx(0.5)
    s.step(20 * MS, (0.0, 0.0), lambda t: (0.2, 0.0, 0.0))
    assert 20 * MS - s.shift_ns == 10 * MS  # the reference's time
    assert s.rate == 0.0
    s.step(1020 * MS, (0.0, 0.0), lambda t: (0.2, 0.0, 0.0))
    assert 1020 * MS - s.shift_ns == 10 * MS  # waited a second
    s.step(1040 * MS, (0.195, 0.0), lambda t: (0.2, 0.0, 0.0))  # released: 5 mm behind
    assert s.rate == 1.0
    s.step(1060 * MS, (0.2, 0.0), lambda t: (0.2, 0.0, 0.0))
    assert 1060 * MS - s.shift_ns == 30 * MS  # on the clock again


def test_the_plan_is_republished_while_the_epoch_moves_and_once_when_it_settles():
    s = TimeScaling(0.01, 0.11)
    due = [s.step(k * 20 * MS, (0.0, 0.0), lambda t: (1.0, 0.0, 0.0))[0] for k in range(26)]
    # rate 0 from the first step: the epoch moves 20 ms per step, republished every 100 ms
    assert sum(due) == 500 * MS // PLAN_EVERY_NS
    # released at 520 ms: back to full speed at once, so the final epoch is latched at once
    # (20 ms after the last republish), then nothing moves
    assert s.step(520 * MS, (1.0, 0.0), lambda t: (1.0, 0.0, 0.0))[0] is True
    assert s.shift_ns == 520 * MS
    assert s.step(540 * MS, (1.0, 0.0), lambda t: (1.0, 0.0, 0.0))[0] is False


def test_the_state_is_evaluated_once_per_step_after_the_time_moved():
    """One evaluation per tick serves the lag and the message (the reference node's)."""
    s, calls = TimeScaling(0.01, 0.11), []

    def state_at(t):
        calls.append((t, s.shift_ns))
        return (0.2, 0.0, 0.0, 0.5, 0.0)
    s.step(0, (0.0, 0.0), state_at)  # rate 0 from here
    assert s.step(20 * MS, None, state_at)[1] == (0.2, 0.0, 0.0, 0.5, 0.0)  # no odometry
    assert calls == [(0, 0), (20 * MS, 20 * MS)]  # at the warped time: the shift moved first


def test_restart_does_not_scale_the_time_no_reference_was_followed():
    s = TimeScaling(0.01, 0.11)
    s.step(0, (0.0, 0.0), lambda t: (1.0, 0.0, 0.0))  # rate 0
    s.restart()
    s.step(10_000 * MS, (0.0, 0.0), lambda t: (0.0, 0.0, 0.0))
    assert s.shift_ns == 0 and s.rate == 1.0


def test_off_by_default_and_lag_stop_must_exceed_lag_slow():
    cfg = load_config()
    assert cfg.scenario.lag_slow == 0.0 and not TimeScaling(0.0, 0.1).on
    off = TimeScaling(0.0, 0.1)  # off: the clock's time, the twist as it is, no replans
    assert [off.step(k * 20 * MS, (0.0, 0.0), lambda t: (5.0, 0.0, 0.0)) for k in range(3)] == \
        [(False, (5.0, 0.0, 0.0))] * 3
    assert off.rate == 1.0 and off.shift_ns == 0
    with pytest.raises(ConfigError, match=r"'scenario.lag_stop' = 0.05 must be more than 'scenario.lag_slow' = 0.05"):
        load_config(overrides={'scenario.lag_slow': 0.05, 'scenario.lag_stop': 0.05})

"""The one time base: integer nanoseconds, the steps of a scenario, scenario t = 0."""
from types import SimpleNamespace

import pytest

from diffbot_interception.core.params import load_config
from diffbot_interception.core.timebase import Timing, ns, scenario_start_ns, seconds


def test_ns_rounds_to_the_nearest_nanosecond():
    assert ns(0.001) == 1_000_000 and ns(0.1 + 0.2) == 300_000_000  # 0.30000000000000004 s
    assert ns(1.4e-9) == 1 and ns(-2.6e-9) == -3
    assert seconds(1_500_000_000) == 1.5


def test_timing_of_the_paper_scenario_and_a_coarser_loop(paper_yaml):
    t = Timing.of(load_config(paper_yaml).scenario)
    assert (t.n_steps, t.n_sub, t.dtc_ns, t.dtp_ns, t.end_ns) == (10_000, 1, 1_000_000, 1_000_000,
                                                                10_000_000_000)
    t = Timing.of(load_config(paper_yaml, {'scenario.dt_control': 0.01,
                                           'scenario.duration': 2.345}).scenario)
    assert (t.n_steps, t.n_sub, t.end_ns) == (234, 10, 2_340_000_000)  # 234.5 rounds to even
    assert t.step_time(7) == (7 * 10_000_000) * 1e-9


def test_scenario_start_by_mode():
    lock = SimpleNamespace(mode='lockstep', start_time=123.0)
    assert scenario_start_ns(lock, 5) == 0
    rt = SimpleNamespace(mode='realtime', start_time=1.7e9)
    assert scenario_start_ns(rt, 5) == 1_700_000_000_000_000_000
    alone = SimpleNamespace(mode='realtime', start_time=0.0)
    assert scenario_start_ns(alone, 42) == 42
    with pytest.raises(ValueError, match='start_time'):
        scenario_start_ns(alone)

"""Outside simulators (issue 21 item 6): every node on /clock (use_sim_time) in realtime.

A stand-in simulator (diffbot_interception.testing.clock_sim: its own unicycle with a
velocity lag) owns /clock and /odom and drives on /cmd_vel; reference, error transform and
controller run as processes with use_sim_time:=true.  At 2x and at 0.5x real time the path
error stays within 10 % + 5 mm of the 1x run's.  The issue asks for the median of 3 runs
per rate; on this shared 2-core machine that is 9 graph start-ups (minutes), so the suite
runs one per rate and benchmarks/bench_sim_time.py makes the full 3 x 3 comparison.
"""
import pytest

from diffbot_interception.testing.clock_sim import run_graph
from diffbot_interception.testing.rosgraph import next_domain


def test_path_error_at_2x_and_half_real_time_matches_1x(spawn, tmp_path):
    errors = {}
    for rate in (1.0, 2.0, 0.5):
        errors[rate] = run_graph(spawn, tmp_path, next_domain(), rate, tag=f'_{rate:g}')
    base = errors[1.0]
    assert 0.0 < base < 0.1, errors   # it follows the circle at all
    for rate in (2.0, 0.5):
        assert abs(errors[rate] - base) <= 0.1 * base + 0.005, errors

"""The stall watch (launch.stall_watch.StallWatch) on progress files written as the nodes write them.

Times are given explicitly (``check(now)``), so these are plain unit tests.
"""
import json
import time

from diffbot_interception.contract import START_GATE
from diffbot_interception.launch.stall_watch import StallWatch


def running_chain(directory):
    """A stall watch over two seconds of steps with every node beating: (watch, the time
    after them [s])."""
    watch = StallWatch(directory, timeout=2.0, start_grace=1.0)
    t = time.monotonic()
    for n in range(1, 9):
        beat_chain(directory, n)
        assert watch.check(t) is None
        t += 0.25
    return watch, t


def beat_chain(directory, n):
    """Every node beats ``n`` times, each answering step ``n``."""
    beat(directory, 'plant', n, odom=n)
    beat(directory, 'reference', n, reference=n)
    beat(directory, 'error_transform', n, tracking_error=n)
    beat(directory, 'controller', n, cmd_vel=n)


def beat(directory, name, n, **stamps):
    (directory / f'{name}.json').write_text(json.dumps({'beat': n, 'stamps': stamps}))


def test_a_plant_in_its_start_gate_is_not_a_stall_but_one_that_never_starts_is(tmp_path):
    t0 = time.monotonic()  # the watch's grace counts from its creation (monotonic clock)
    watch = StallWatch(tmp_path, timeout=2.0, start_grace=1.0)
    t, n = t0, 0
    while t < t0 + START_GATE + 0.5:  # waiting for subscribers, beating, no /odom yet
        n += 1
        for name in ('plant', 'reference', 'error_transform', 'controller'):
            beat(tmp_path, name, n)
        assert watch.check(t) is None, f'stalled at {t - t0} s inside the start gate'
        t += 0.25
    while watch.check(t) is None and t < t0 + 60.0:
        n += 1
        for name in ('plant', 'reference', 'error_transform', 'controller'):
            beat(tmp_path, name, n)
        t += 0.25
    assert watch.check(t) == ('plant', 'it never published /odom')
    assert START_GATE + 1.0 + 2.0 <= t - t0 < START_GATE + 1.0 + 2.0 + 1.0


def test_a_silent_node_is_named_once_the_steps_stop(tmp_path):
    watch, t = running_chain(tmp_path)
    for n in range(9, 30):  # the controller hangs: no beat, no command; the others beat on
        for name in ('plant', 'reference', 'error_transform'):
            beat(tmp_path, name, n, **{'plant': {'odom': 8}, 'reference': {'reference': 8},
                                       'error_transform': {'tracking_error': 8}}[name])
        found = watch.check(t)
        t += 0.25
        if found is not None:
            break
    assert found is not None and found[0] == 'controller' and 'not responded' in found[1]


def test_a_node_stopped_mid_step_is_named_though_the_waiting_plant_stops_beating_too(tmp_path):
    """The loaded case (issue 25): error_transform is stopped (SIGSTOP) mid-step; the plant,
    waiting for its answer, stops beating as well (starved by a loaded machine, or blocked
    sending to the stopped reader), here even before error_transform's last beat.  Both are
    silent at the timeout; the plant's beat used to be looked at first, so the plant was
    blamed.  The one that has not answered the plant's step is the one that stopped it."""
    watch, t = running_chain(tmp_path)
    # step 9: the plant publishes /odom 9 and, waiting for the answer, stops beating (its
    # loop starved or blocked); the reference answers; error_transform beats once more
    # (its last write before it was stopped, still at step 8) and is silent from then on
    beat(tmp_path, 'plant', 9, odom=9)
    beat(tmp_path, 'reference', 9, reference=9)
    beat(tmp_path, 'error_transform', 9, tracking_error=8)
    found = None
    for k in range(1, 40):
        beat(tmp_path, 'reference', 9 + k, reference=9)
        beat(tmp_path, 'controller', 9 + k, cmd_vel=8)
        found = watch.check(t)
        t += 0.5  # bringup's STALL_CHECK
        if found is not None:
            break
    assert found is not None
    assert found[0] == 'error_transform' and 'not responded' in found[1], found


def test_of_silent_nodes_that_all_answered_the_one_silent_longest_is_named(tmp_path):
    """The plant itself stopped after its step was answered; a chain node that then blocks
    (sending to the stopped plant) is silent for less time: the plant is named."""
    watch, t = running_chain(tmp_path)
    found = None
    for k in range(1, 40):  # the plant is silent from here; the controller 1 s later
        beat(tmp_path, 'reference', 8 + k, reference=8)
        beat(tmp_path, 'error_transform', 8 + k, tracking_error=8)
        if k <= 2:
            beat(tmp_path, 'controller', 8 + k, cmd_vel=8)
        found = watch.check(t)
        t += 0.5
        if found is not None:
            break
    assert found is not None and found[0] == 'plant' and 'not responded' in found[1], found


def test_a_live_node_that_stopped_answering_is_named_though_the_plant_is_silent(tmp_path):
    """The controller still beats (its process is alive: an exception in a callback) but no
    longer answers; the plant, waiting on a loaded machine, has stopped beating too."""
    watch, t = running_chain(tmp_path)
    beat(tmp_path, 'plant', 9, odom=9)
    found = None
    for k in range(1, 40):
        beat(tmp_path, 'reference', 9 + k, reference=9)
        beat(tmp_path, 'error_transform', 9 + k, tracking_error=9)
        beat(tmp_path, 'controller', 9 + k, cmd_vel=8)
        found = watch.check(t)
        t += 0.5
        if found is not None:
            break
    assert found is not None and found[0] == 'controller', found
    assert 'its /cmd_vel stopped' in found[1], found

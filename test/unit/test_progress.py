"""The stall watch (launch.stall_watch.StallWatch) on progress files written as the nodes write them.

Times are given explicitly (``check(now)``), so these are plain unit tests.
"""
import json
import time

from diffbot_interception.contract import START_GATE
from diffbot_interception.launch.stall_watch import StallWatch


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
    watch = StallWatch(tmp_path, timeout=2.0, start_grace=1.0)
    t = time.monotonic()
    for n in range(1, 9):  # two seconds of steps, every node beating
        beat(tmp_path, 'plant', n, odom=n)
        beat(tmp_path, 'reference', n, reference=n)
        beat(tmp_path, 'error_transform', n, tracking_error=n)
        beat(tmp_path, 'controller', n, cmd_vel=n)
        assert watch.check(t) is None
        t += 0.25
    for n in range(9, 30):  # the controller hangs: no beat, no command; the others beat on
        for name in ('plant', 'reference', 'error_transform'):
            beat(tmp_path, name, n, **{'plant': {'odom': 8}, 'reference': {'reference': 8},
                                       'error_transform': {'tracking_error': 8}}[name])
        found = watch.check(t)
        t += 0.25
        if found is not None:
            break
    assert found is not None and found[0] == 'controller' and 'not responded' in found[1]

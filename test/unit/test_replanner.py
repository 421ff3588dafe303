"""The reference node's worker for replans (nodes.replanner): one at a time, newest kept, taken once."""
import threading
import time

import pytest

pytest.importorskip('rclpy')

from diffbot_interception.core.paths.timed import PathError  # noqa: E402
from diffbot_interception.nodes.replanner import Replanner  # noqa: E402


def wait_for(pred, timeout=5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.005)
    return False


def test_a_path_is_prepared_off_the_callers_thread_and_taken_once():
    seen = []
    r = Replanner(lambda job: (seen.append(threading.current_thread().name), job)[1])
    r.submit('a', 1)
    assert wait_for(lambda: r.pending() and r.result is not None)
    assert r.take() == ('a', 1) and r.take() is None and not r.pending()
    assert seen == ['replanner']
    r.close()


def test_while_one_is_prepared_only_the_newest_waiting_one_is_kept():
    gate, done = threading.Event(), []
    r = Replanner(lambda job: (gate.wait(5.0), done.append(job[0]), job[0])[2])
    r.submit('first')
    assert wait_for(lambda: r.busy)
    r.submit('second')
    r.submit('third')   # replaces 'second' before it was started
    gate.set()
    assert wait_for(lambda: r.result is not None) and r.take() == 'first'
    assert wait_for(lambda: r.result is not None) and r.take() == 'third'
    assert done == ['first', 'third']
    r.close()


def test_the_next_waits_until_the_last_result_is_taken():
    r = Replanner(lambda job: job[0])
    r.submit(1)
    assert wait_for(lambda: r.result is not None)
    r.submit(2)
    time.sleep(0.1)
    assert r.waiting == (2,)   # not prepared from a reference that is not in force yet
    assert r.take() == 1
    assert wait_for(lambda: r.result is not None) and r.take() == 2
    r.close()


def test_discard_drops_what_is_under_way_and_errors_come_back():
    gate = threading.Event()

    def prepare(job):
        gate.wait(5.0)
        if job[0] == 'bad':
            raise PathError('the path is empty')
        return job[0]
    r = Replanner(prepare)
    r.submit('goal')
    assert wait_for(lambda: r.busy)
    r.discard()   # the goal was cancelled while its plan was prepared
    gate.set()
    assert wait_for(lambda: not r.busy) and r.take() is None
    r.submit('bad')
    assert wait_for(lambda: r.result is not None)
    assert isinstance(r.take(), PathError)
    r.close()

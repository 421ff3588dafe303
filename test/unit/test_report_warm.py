"""launch.report_warm: the report's modules loaded on a thread in lockstep runs; no thread
where no report on a bag follows or in realtime (a robot's latencies)."""
import sys
from types import SimpleNamespace

import pytest

from diffbot_interception.launch import report_warm


def _args(**kw):
    base = dict(no_record=False, standing=False, excite=False, no_figures=False)
    return SimpleNamespace(**{**base, **kw})


@pytest.mark.parametrize('kw, mode', [({'no_record': True}, 'lockstep'), ({'standing': True}, 'lockstep'),
                                      ({'excite': True}, 'lockstep'), ({}, 'realtime')])
def test_no_thread_without_a_lockstep_report(kw, mode):
    assert report_warm.start(_args(**kw), mode) is None


def test_the_thread_loads_the_report_modules_and_is_joined():
    thread = report_warm.start(_args(), 'lockstep')
    assert thread is not None
    report_warm.wait(thread)
    assert not thread.is_alive()
    assert all(name in sys.modules for name in report_warm.MODULES)

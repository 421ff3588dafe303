"""pytest plugin: a test that leaves a process running fails, and the process is ended.

Loaded with ``-p diffbot_interception.testing.leaks`` (pyproject's pytest ``addopts``).
At the start of the session it puts a token of its own in ``os.environ``
(``DIFFBOT_TEST_SESSION``); every process the tests start inherits it, through the graph
harness or any plain ``subprocess`` call, and so does everything those processes start
(bringup's nodes, also once bringup is gone).  After each test, once its fixtures are torn
down, a process still carrying the token ``SETTLE`` seconds later is a leftover: it is
ended (SIGINT, then SIGKILL) and the test errors, naming it.  Processes of other pytest
sessions on the machine have other tokens and are never touched.  A fixture of a wider
scope than a function must therefore not keep a process running across tests.
"""
from __future__ import annotations

import os
import uuid

import psutil
import pytest

from diffbot_interception.testing.graph import end_processes, running, tagged

SESSION_VAR = 'DIFFBOT_TEST_SESSION'
SETTLE = 1.0  # [s] a process already on its way out gets this long to go


def pytest_configure(config) -> None:
    os.environ[SESSION_VAR] = uuid.uuid4().hex


def _describe(proc: psutil.Process) -> str:
    try:
        return f'pid {proc.pid}: {" ".join(proc.cmdline())[:160]}'
    except psutil.Error:
        return f'pid {proc.pid}'


def _own_helper(proc: psutil.Process) -> bool:
    """multiprocessing's resource tracker of this very process (Dask's LocalCluster starts
    it): one per interpreter, it lives as long as the test process and ends with it."""
    try:
        return proc.ppid() == os.getpid() and any(
            'multiprocessing.resource_tracker' in part for part in proc.cmdline())
    except psutil.Error:
        return False


def leftovers(settle: float = SETTLE) -> list[psutil.Process]:
    """Processes of this session still alive ``settle`` [s] after they were first seen."""
    found = [p for p in tagged(os.environ[SESSION_VAR], SESSION_VAR) if not _own_helper(p)]
    if not found:
        return []
    _, alive = psutil.wait_procs(found, timeout=settle)
    return [p for p in alive if running(p)]


@pytest.fixture(autouse=True)
def no_leftover_processes(request):
    """Fail the test that leaves a process behind (after ending it)."""
    yield
    left = leftovers()
    if left:
        names = [_describe(p) for p in left]
        end_processes(left)
        pytest.fail(f'{request.node.nodeid} left {len(left)} process(es) running (now ended): '
                    + '; '.join(names), pytrace=False)

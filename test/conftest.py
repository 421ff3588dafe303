"""Shared test fixtures: the repository root, the paper scenario's parameter file, and
``spawn`` for processes of a graph (the harness in ``diffbot_interception.testing``).

The plugin ``diffbot_interception.testing.leaks`` (loaded by pyproject's addopts) fails
any test that leaves a process running.

Under pytest-xdist (``make test``: ``-n 2 --dist loadgroup``) the controller compiles the
numba kernels once before the workers start (testing/warm.py); every test file is one
xdist group (its module fixtures run once), except the timing-sensitive files of
:data:`SERIAL`, which share the group ``serial`` (one worker, one after another) and are
handed out first, then the other graph files, then the unit tests (longest first).
The slow offline tests (:data:`FULL_FILES`, and those using :data:`FULL_FIXTURES`) carry the
marker ``full``: ``make check`` leaves them out (``-m 'not full'``), ``make test`` runs them.
"""
import subprocess
from pathlib import Path

import pytest

from diffbot_interception.testing.graph import GraphProcess

REPO = Path(__file__).resolve().parents[1]
PAPER_YAML = REPO / 'config' / 'paper_circle.yaml'

#: files whose assertions time a real graph (latency, periods, seconds to stop, CPU load):
#: under xdist they run one after another on one worker (the other runs the rest)
SERIAL = ('test_lockstep_hardening.py', 'test_live_realtime.py', 'test_graph.py',
          'test_faults.py', 'test_controller_manners.py', 'test_identify_graph.py',
          'test_reference_source.py', 'test_composed.py', 'test_live_graph.py',
          'test_robot_env.py', 'test_standing.py', 'test_harness.py', 'test_graph_path.py',
          'test_identify_bases_graph.py', 'test_sim_time.py',
          'test_foxglove_live.py', 'test_foxglove_tap.py', 'test_chain.py', 'test_readme_commands.py',
          'test_driver_restart.py', 'test_followers_realtime.py')


#: slow offline tests (an install into a new venv, a colcon build, whole reproductions, a Dask
#: cluster): marker ``full``, run by make test, left out of make check's edit loop
FULL_FILES = ('test_reproduce.py',)
FULL_FIXTURES = ('pip_venv', 'colcon_ws', 'slow_spec')


def _xdist_workers(config) -> int:
    try:
        n = config.getoption('numprocesses')
    except ValueError:  # pytest-xdist is not installed
        return 0
    return int(n or 0) if not isinstance(n, str) else 2


def pytest_configure(config):
    """On the xdist controller only: compile the numba kernels before the workers start."""
    if hasattr(config, 'workerinput') or _xdist_workers(config) == 0:
        return
    from diffbot_interception.testing.warm import warm
    took = warm()
    print(f'\nnumba kernels ready in {took:.1f} s (before the xdist workers)', flush=True)


@pytest.hookimpl(tryfirst=True)  # before xdist's worker hook reads the groups
def pytest_collection_modifyitems(config, items):
    """xdist groups (see the module docstring) and their order: serial, graph, unit."""
    def rank(item):
        path = Path(str(item.fspath))
        return 0 if path.name in SERIAL else (1 if path.parent.name == 'graph' else 2)

    for item in items:
        path = Path(str(item.fspath))
        group = 'serial' if path.name in SERIAL else f'{path.parent.name}/{path.name}'
        item.add_marker(pytest.mark.xdist_group(group))
        if path.name in SERIAL:  # make test runs these in a pass of their own
            item.add_marker(pytest.mark.serial)
        if path.name in FULL_FILES or any(f in getattr(item, 'fixturenames', ()) for f in FULL_FIXTURES):
            item.add_marker(pytest.mark.full)
    items.sort(key=rank)  # stable: the order within a file is kept


@pytest.fixture(scope='session')
def repo_root() -> Path:
    """The repository root (the directory holding setup.py)."""
    return REPO


@pytest.fixture(scope='session')
def paper_yaml() -> Path:
    """``config/paper_circle.yaml``: the paper's scenario, Tables 1-4."""
    return PAPER_YAML


@pytest.fixture
def spawn(tmp_path):
    """``spawn(name, args, domain)``: a `GraphProcess` logging to ``tmp_path/<name>.log``
    (its ``log_path``), in ``tmp_path``; stopped on teardown (SIGINT, then SIGKILL)."""
    started = []

    def start(name, args, domain):
        proc = GraphProcess(args, domain, log=tmp_path / f'{name}.log', cwd=tmp_path)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop(timeout=10)


@pytest.fixture
def tmpfs(tmp_path):
    """Mount a small tmpfs (a real filesystem that fills up); unmounted on teardown.

    ``tmpfs(size='1m')`` returns the mount point. Needs root (the CI machines run as
    root); elsewhere the test is skipped.
    """
    import os
    mounts = []

    def mount(size='1m'):
        if os.geteuid() != 0:
            pytest.skip('mounting a tmpfs needs root')
        point = tmp_path / f'tmpfs{len(mounts)}'
        point.mkdir()
        subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs', str(point)],
                       check=True, capture_output=True)
        mounts.append(point)
        return point

    try:
        yield mount
    finally:
        for point in reversed(mounts):
            if subprocess.run(['umount', str(point)], capture_output=True).returncode != 0:
                subprocess.run(['umount', '-l', str(point)], capture_output=True)

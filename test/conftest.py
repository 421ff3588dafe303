"""Shared test fixtures: the repository root, the paper scenario's parameter file, and
``spawn`` for processes of a graph (the harness in ``diffbot_interception.testing``).

The plugin ``diffbot_interception.testing.leaks`` (loaded by pyproject's addopts) fails
any test that leaves a process running.
"""
import subprocess
from pathlib import Path

import pytest

from diffbot_interception.testing.graph import GraphProcess

REPO = Path(__file__).resolve().parents[1]
PAPER_YAML = REPO / 'config' / 'paper_circle.yaml'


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

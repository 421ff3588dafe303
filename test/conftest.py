"""Shared test fixtures: the repository root and the paper scenario's parameter file."""
import subprocess
from pathlib import Path

import pytest

from rosgraph import graph_env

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
    """Start processes (output in ``tmp_path/<name>.log``); kill leftovers on teardown."""
    started = []

    def start(name, args, domain):
        log = open(tmp_path / f'{name}.log', 'w')
        proc = subprocess.Popen(args, env=graph_env(domain), stdout=log,
                                stderr=subprocess.STDOUT, cwd=tmp_path)
        proc.log_path = tmp_path / f'{name}.log'
        started.append((proc, log))
        return proc

    yield start
    for proc, log in started:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=10)
        log.close()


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

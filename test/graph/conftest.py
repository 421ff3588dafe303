"""Fixtures shared by graph files: the README's excitation of the stand-in driver and its
identification.

``excitation`` runs README "On your robot" step 1 (:data:`README_EXCITE`, the bringup
command as written, ``--out`` in a temporary directory) once per session against the
stand-in driver (testing/standin.py, ``--seed 3``) in a quiet ROS domain.  Its users,
test_identify_graph.py (the bag, identify, tune, deploy) and test_readme_commands.py (the
README line runs and leaves its bag), are both in conftest's SERIAL group, so under xdist
they share one worker and so one excitation; the fixture keeps no process across tests.
``identification`` runs README step 2 (:data:`README_IDENTIFY`, ``diffbot identify``) on
its bag once, for the same two files.
"""
import pytest

from diffbot_interception.testing.robotgraph import (
    README_EXCITE,
    README_IDENTIFY,
    diffbot,
    quiet_domain,
    start_standin,
    stop,
)
from diffbot_interception.testing.rosgraph import run_bringup


@pytest.fixture(scope='session')
def excitation(tmp_path_factory):
    """(run directory, bringup's stdout) of :data:`README_EXCITE` against the stand-in."""
    root = tmp_path_factory.mktemp('excite')
    domain = quiet_domain()
    driver = start_standin(root, domain, '--seed', '3')
    args = list(README_EXCITE)
    del args[args.index('--out'):args.index('--out') + 2]  # run_bringup gives its own
    try:
        proc = run_bringup(root / 'run', *args, domain=domain, timeout=120)
    finally:
        stop(*driver)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return root / 'run', proc.stdout


@pytest.fixture(scope='session')
def identification(excitation):
    """(CompletedProcess, wall time [s], robot.yaml) of :data:`README_IDENTIFY` on the
    excitation's bag, robot.yaml written beside it (in the run directory)."""
    run_dir, _ = excitation
    args = [str(run_dir / 'bag') if a == 'runs/excite/bag' else a for a in README_IDENTIFY]
    args[args.index('--out') + 1] = str(run_dir / 'robot.yaml')
    proc, wall = diffbot(*args)
    return proc, wall, run_dir / 'robot.yaml'

"""A run directory that holds a run is refused (issue 16 item 2), and replaced with
``--overwrite``: three short lockstep bringups.

Was in test_lockstep_hardening.py (conftest's SERIAL group); here in the parallel pass:
lockstep, and the refusal comes before any node starts (its 20 s bound is generous for
that under any load).
"""
import time

import pytest

from diffbot_interception.testing.rosgraph import run_bringup

pytestmark = pytest.mark.timeout(150)


def test_a_run_directory_that_holds_a_run_is_refused(tmp_path):
    out = tmp_path / 'run'
    first = run_bringup(out, '--duration', '0.05', '--no-record', timeout=120)
    assert first.returncode == 0, first.stderr
    before = {p.name: p.stat().st_mtime_ns for p in (out / 'logs').iterdir()}
    params = (out / 'params.yaml').read_text()
    t0 = time.monotonic()
    again = run_bringup(out, '--duration', '0.05', timeout=120)
    assert again.returncode == 2 and time.monotonic() - t0 < 20
    lines = again.stderr.strip().splitlines()
    assert len(lines) == 1 and '--out' in lines[0] and '--overwrite' in lines[0], again.stderr
    assert {p.name: p.stat().st_mtime_ns for p in (out / 'logs').iterdir()} == before
    assert (out / 'params.yaml').read_text() == params and not (out / 'bag').exists()
    third = run_bringup(out, '--duration', '0.05', '--overwrite', timeout=120)
    assert third.returncode == 0, third.stderr
    assert (out / 'bag' / 'metadata.yaml').exists()
    log = out / 'logs' / 'composed.log'  # the default for a simulation: one process
    assert log.stat().st_mtime_ns > before['composed.log'] and 'bag closed' in log.read_text()

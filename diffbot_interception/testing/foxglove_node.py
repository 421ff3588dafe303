"""The independent Foxglove client of the tests: diffbot_interception/testing/foxglove_client/client.js under Node.

:func:`ensure_client` installs its pinned npm packages (``npm ci`` from the committed
package-lock.json) into ``diffbot_interception/testing/foxglove_client/node_modules`` once, so the suite's own two
commands set it up; it skips the test only where Node or npm is missing or the npm registry
cannot be reached, and fails on any other npm error.  :func:`run_client` runs the script and
returns what it printed (one JSON object).
"""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest

CLIENT_DIR = Path(__file__).resolve().parent / 'foxglove_client'
SCRIPT = CLIENT_DIR / 'client.js'
#: npm's words for "the registry cannot be reached" (DNS, refused, timed out, offline)
UNREACHABLE = re.compile(r'ENOTFOUND|EAI_AGAIN|ECONNREFUSED|ETIMEDOUT|ECONNRESET|ENETUNREACH|'
                         r'network request .* failed|offline', re.I)


def _installed() -> bool:
    """node_modules holds what package-lock.json says (npm's own record, newer than the lock)."""
    record = CLIENT_DIR / 'node_modules' / '.package-lock.json'
    lock = CLIENT_DIR / 'package-lock.json'
    return record.exists() and record.stat().st_mtime >= lock.stat().st_mtime


def ensure_client() -> str:
    """Path of ``node``, with the client's packages installed; pytest.skip where impossible."""
    node, npm = shutil.which('node'), shutil.which('npm')
    if node is None or npm is None:
        pytest.skip('Node.js and npm are needed for the independent Foxglove client '
                    '(@foxglove/ws-protocol); install them (node >= 18)')
    if _installed():
        return node
    done = subprocess.run([npm, 'ci', '--no-audit', '--no-fund', '--loglevel=error'],
                          cwd=CLIENT_DIR, capture_output=True, text=True, timeout=300)
    if done.returncode != 0:
        text = done.stdout + done.stderr
        if UNREACHABLE.search(text):
            pytest.skip(f'the npm registry cannot be reached for the Foxglove client: '
                        f'{text.strip().splitlines()[-1] if text.strip() else ""}')
        raise AssertionError(f'npm ci in {CLIENT_DIR} failed (exit {done.returncode}):\n{text}')
    return node


def run_client(node: str, options: dict, timeout: float) -> dict:
    """Run client.js with ``options`` (see the script's header); its JSON result."""
    done = subprocess.run([node, str(SCRIPT), json.dumps(options)], capture_output=True,
                          text=True, timeout=timeout)
    assert done.returncode == 0, f'client.js exited {done.returncode}:\n{done.stderr[-3000:]}'
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith('{')]
    assert lines, f'client.js printed no result:\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}'
    return json.loads(lines[-1])


def wait_for_bridge(run_dir: Path, timeout: float = 30.0) -> str:
    """The URL the live view printed in a bringup run: in the composed process's log (the
    default, on the recorder's messages) or in its own process's (``logs/foxglove.log``)."""
    logs = [Path(run_dir) / 'logs' / name for name in ('composed.log', 'foxglove.log')]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for log in logs:
            text = log.read_text(errors='replace') if log.exists() else ''
            if 'listening on ws://' in text:
                return bridge_url(text)
        time.sleep(0.1)
    raise TimeoutError(f'no "listening on ws://" line in {", ".join(map(str, logs))} '
                       f'after {timeout:g} s')


def bridge_stats(run_dir: Path) -> str:
    """The live view's closing line ("N messages forwarded..."), '' if none."""
    for name in ('composed.log', 'foxglove.log'):
        log = Path(run_dir) / 'logs' / name
        text = log.read_text(errors='replace') if log.exists() else ''
        if 'foxglove_live: stopped; ' in text:
            return text.rsplit('foxglove_live: stopped; ', 1)[1].splitlines()[0]
    return ''


def bridge_url(log_text: str) -> str:
    """The ``ws://host:port`` foxglove_live printed (started with ``--foxglove 0``)."""
    found = re.search(r'listening on (ws://[0-9.]+:\d+)', log_text)
    assert found, f'no "listening on ws://..." line in the bridge log:\n{log_text}'
    return found.group(1)


def viewed_lockstep_run(node: str, out: Path, *how: str, dt_control: float, keep=('/odom',)):
    """A 2 s lockstep ``bringup --foxglove 0`` run into ``out`` (``how``: e.g. --processes)
    whose step 0 waits for the recorder and the bridge (ros.wait_for_subscribers=2), watched
    by the Node client from its start; (exit code, stdout, stderr, the client's result)."""
    from diffbot_interception.testing.rosgraph import next_domain, start_bringup
    proc = start_bringup(out, *how, '--duration', 2.0, '--foxglove', 0, '--no-figures', '--set',
                         f'scenario.dt_control={dt_control}', 'ros.wait_for_subscribers=2',
                         domain=next_domain())
    try:
        url = wait_for_bridge(out)
        result = run_client(node, {'url': url, 'seconds': 25.0, 'keep': list(keep)}, timeout=60)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        proc.stop()
    return proc.returncode, stdout, stderr, result

"""ROS domain ids for test and benchmark graphs, never shared by two processes at once.

Every graph of the suite lives in a ROS_DOMAIN_ID of its own with localhost-only
discovery.  When several test processes run at once (pytest-xdist workers, two
checkouts tested side by side, a benchmark beside the suite), a fixed domain per test
file is not enough: two processes would put their graphs on one domain and hear each
other.  So a process *claims* its domains: `claim` takes an exclusive, non-blocking
``flock`` on ``<lock dir>/<id>.lock`` and keeps it open until the process exits (the
kernel drops the lock then, also after SIGKILL), so no other process on this machine
claims the same id meanwhile.  A process claims `BLOCK` ids the first time it asks
and hands them out in turn (`next_domain`); graphs that must be alone on a domain ask
for a fresh one with `claim`.

Domain ids run from 1 to 230 (Fast DDS's port arithmetic allows up to 232); 0, the
ROS default, is never used, so a forgotten graph of someone else's is not heard.
"""
from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

#: ids a process claims at its first `next_domain` call, handed out in turn
BLOCK = 12
LOWEST, HIGHEST = 1, 230
LOCK_DIR = Path(os.environ.get('DIFFBOT_DOMAIN_LOCKS',
                               Path(tempfile.gettempdir()) / 'diffbot-domains'))

_held: dict[int, int] = {}   # domain id -> open lock file descriptor
_cycle: list[int] = []
_turn = 0


class NoDomainLeft(RuntimeError):
    """Every domain id of LOWEST..HIGHEST is claimed by some process."""


def _try(domain: int) -> bool:
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    fd = os.open(LOCK_DIR / f'{domain}.lock', os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return False
    os.set_inheritable(fd, False)
    _held[domain] = fd
    return True


def claim(count: int = 1) -> list[int]:
    """Claim ``count`` domain ids no other live process holds; held until this process
    exits or `release` gives them back."""
    got = []
    start = LOWEST + (os.getpid() * 7) % (HIGHEST - LOWEST + 1)  # spread the searches
    for k in range(HIGHEST - LOWEST + 1):
        domain = LOWEST + (start - LOWEST + k) % (HIGHEST - LOWEST + 1)
        if domain not in _held and _try(domain):
            got.append(domain)
            if len(got) == count:
                return got
    release(got)
    raise NoDomainLeft(f'no free ROS domain id in {LOWEST}-{HIGHEST} '
                       f'(locks in {LOCK_DIR}); too many test processes at once?')


def release(domains) -> None:
    """Give claimed domain ids back."""
    for domain in list(domains):
        fd = _held.pop(domain, None)
        if fd is not None:
            os.close(fd)
        if domain in _cycle:
            _cycle.remove(domain)


def next_domain() -> int:
    """The next of this process's claimed domain ids (claimed on first use), in turn."""
    global _turn
    if not _cycle:
        _cycle.extend(claim(BLOCK))
    domain = _cycle[_turn % len(_cycle)]
    _turn += 1
    return domain


def held() -> list[int]:
    """The domain ids this process holds."""
    return sorted(_held)

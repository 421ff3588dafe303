"""The one switch between plain Python and numba for the scalar kernels.

Every equation of the core is a scalar function on floats written with ``math`` and
decorated with :func:`kernel`.  The ROS nodes call these functions one sample at a
time; the batch simulator calls the very same functions from compiled loops, where
they are inlined.  With ``NUMBA_DISABLE_JIT=1`` (numba's own switch) they are plain
Python, which the benchmark uses as the baseline.

numba's on-disk cache does not notice when a kernel called by a cached function
changes, so unless ``NUMBA_CACHE_DIR`` is set the cache lives in a directory named
after a hash of the core's sources: an edited core never runs stale machine code.
"""
import hashlib
import os
import tempfile
from pathlib import Path

try:
    import numba
except ImportError:  # pragma: no cover - numba is a hard dependency in requirements.txt
    numba = None

JIT_OPTIONS = dict(cache=True, nogil=True, error_model='numpy')


def _cache_dir() -> str:
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.rglob('*.py')):  # subpackages (paths/) too
        digest.update(path.read_bytes())
    base = Path(os.environ.get('XDG_CACHE_HOME', Path.home() / '.cache'))
    for root in (base, Path(tempfile.gettempdir())):
        target = root / 'diffbot_interception' / f'numba-{digest.hexdigest()[:16]}'
        try:
            target.mkdir(parents=True, exist_ok=True)
            return str(target)
        except OSError:
            continue
    return ''


if numba is not None and not os.environ.get('NUMBA_CACHE_DIR'):
    _dir = _cache_dir()
    if _dir:
        numba.config.CACHE_DIR = _dir


def kernel(fn):
    """Compile ``fn`` with numba (nopython, cached, inlined into compiled callers)."""
    if numba is None:
        return fn
    return numba.njit(inline='always', **JIT_OPTIONS)(fn)

"""The one switch between plain Python and numba for the scalar kernels.

Every equation of the core is a scalar function on floats written with ``math`` and
decorated with :func:`kernel`.  The ROS nodes call these functions one sample at a
time; the batch simulator calls the very same functions from compiled loops.  With
``NUMBA_DISABLE_JIT=1`` (numba's own switch) they are plain Python, which the benchmark
uses as the baseline.

A kernel is compiled once as a function of its own and marked ``forceinline`` (LLVM's
``alwaysinline``): LLVM inlines it into every compiled caller, so the loop runs as if it
were written out (sin/cos shared, constants folded), while numba never copies the
kernel's IR into its callers.  ``inline='always'`` (numba's IR-level inlining, used
before) gave the same machine code but deep-copied each callee's IR at every call site:
the batch simulator's cold compile took 102 s of CPU, against 10 s now (issue 25).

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
    """Compile ``fn`` with numba (nopython, cached; LLVM inlines it into compiled callers)."""
    if numba is None:
        return fn
    return numba.njit(forceinline=True, **JIT_OPTIONS)(fn)

"""The report's imports and matplotlib's first draw, on a thread while the graph runs.

bringup sits idle while the graph runs in its own process, then reports on the bag:
importing numpy's, numba's and matplotlib's modules and drawing a first text (fonts,
mathtext, the PNG encoder) took about a second of that report, one core's work while
the other waited (issue 25, ``make run``).  :func:`start` does that work on a daemon
thread when the graph starts; :func:`wait` joins it before the report, which then finds
the modules loaded (an import the thread could not finish is imported, and fails with
its own message, by the report itself).  The thread is joined before the report forks
its figure process (:mod:`diffbot_interception.plot_jobs` draws serially while another
thread runs).  :func:`freeze` takes what is loaded out of the garbage collector's walks.
"""
from __future__ import annotations

import gc
import importlib
import io
import threading

#: what the report of a timed experiment imports (bringup.finish_run, tools.bag_metrics)
MODULES = ('diffbot_interception.tools.bag_metrics', 'diffbot_interception.tools.results',
           'diffbot_interception.plots')


def _warm(figures: bool) -> None:
    try:
        for name in MODULES:
            importlib.import_module(name)
        if figures:
            from matplotlib.figure import Figure
            fig = Figure(figsize=(1, 1))
            fig.text(0.5, 0.5, r'$\theta_e$ [rad]')
            fig.savefig(io.BytesIO(), format='png')
    except Exception:  # noqa: BLE001 - the report imports again and reports what failed
        pass


def start(args, mode: str) -> threading.Thread | None:
    """The warming thread, started; None when no report on a bag follows (--no-record,
    --standing, --excite: each reports its own way) and in realtime ``mode`` (a second of
    CPU beside the nodes would count in a robot's latencies; lockstep's steps only wait)."""
    if args.no_record or args.standing or args.excite or mode != 'lockstep':
        return None
    thread = threading.Thread(target=_warm, args=(not args.no_figures,), name='report-warm',
                              daemon=True)
    thread.start()
    return thread


def wait(thread: threading.Thread | None) -> None:
    """Join the warming thread (None: nothing to wait for), then :func:`freeze`: the
    report's collections no longer walk every object of the modules loaded."""
    if thread is not None:
        thread.join()
    freeze()


def freeze() -> None:
    """Move every object now alive out of the garbage collector's generations
    (``gc.freeze``): its full collections (while the report reads 50,000 messages) and the
    interpreter's last one at exit (about 0.5 s with numba and matplotlib loaded) skip them."""
    gc.freeze()

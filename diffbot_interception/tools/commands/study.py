"""``diffbot study SPEC.yaml``: Monte Carlo robustness and sensitivity studies, local or on Dask.

The spec format is in :mod:`diffbot_interception.studies.design`; running in
:mod:`..study_run`; the output directory and resume in :mod:`..study_store`; the
statistics, claims and STUDY.md in :mod:`..study_stats` and :mod:`..study_report`.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from diffbot_interception.core.errors import UsageError

DESCRIPTION = """\
Run a study: every combination of the spec over Monte Carlo draws of any parameters
(uniform, normal, choice) and grid points, paired (every combo sees the same draws).
Writes into DIR: samples.csv (one row per sample x combo x grid point), summary.json
(per combo and grid point: n, diverged, mean, std, bootstrap 95 % CI, quantiles; paired
comparisons with their CIs; the paper's claims judged), STUDY.md and figures/.

By default it runs here on all cores (no service needed).  --workers N starts a local
Dask cluster of N worker processes; --scheduler tcp://HOST:PORT uses a running one
(start it with `dask scheduler`, and `dask worker tcp://HOST:PORT --nthreads 1` per
core on each machine).  Results are identical whichever way it runs."""

EPILOG = """\
examples:
  diffbot study config/studies/paper_robustness.yaml --out runs/robustness
  diffbot study config/studies/sensitivity.yaml --workers 2
  diffbot study spec.yaml --out runs/s --resume          # continue an interrupted study
exit codes: 0 done; 1 incomplete (the missing rows are named; rerun with --resume);
2 bad spec or arguments (one line naming the key); 130 interrupted (rerun with --resume)."""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Create the ``study`` subcommand's parser and set its ``func``."""
    p = subparsers.add_parser('study', description=DESCRIPTION, epilog=EPILOG,
                              help='Monte Carlo robustness/sensitivity studies (local or Dask)',
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('spec', type=Path, metavar='SPEC.yaml', help='the study specification')
    p.add_argument('--out', type=Path, default=None, metavar='DIR',
                   help='output directory (default: runs/<UTC YYYYmmddTHHMMSSZ>_study_<spec>/)')
    where = p.add_mutually_exclusive_group()
    where.add_argument('--scheduler', metavar='ADDRESS', default=None,
                       help='address of a running Dask scheduler, e.g. tcp://127.0.0.1:8786')
    where.add_argument('--workers', type=int, default=None, metavar='N',
                       help='start a local Dask cluster of N worker processes')
    p.add_argument('--resume', action='store_true',
                   help='continue the study DIR holds (same spec), running only missing chunks')
    p.add_argument('--no-figures', dest='figures', action='store_false', help='skip the figures')
    p.set_defaults(func=run)
    return p


def _client(args):
    """(Dask client or None, what runs it, a closer)."""
    if args.scheduler is None and args.workers is None:
        return None, 'local', lambda: None
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - dask[distributed] is in requirements.txt
        raise UsageError('--scheduler/--workers need dask.distributed (pip install "dask[distributed]")') from None
    if args.workers is not None:
        if args.workers < 1:
            raise UsageError(f'--workers must be at least 1, got {args.workers}')
        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                               host='127.0.0.1', dashboard_address=None)
        client = Client(cluster)
        return client, f'dask LocalCluster, {args.workers} workers', lambda: (client.close(), cluster.close())
    try:
        client = Client(args.scheduler, timeout=10)
    except (OSError, TimeoutError, ValueError) as exc:
        raise UsageError(f'--scheduler {args.scheduler}: cannot connect ({exc})') from None
    n = len(client.scheduler_info().get('workers', {}))
    return client, f'dask scheduler {args.scheduler}, {n} workers', client.close


def _missing(spec, failed, all_chunks) -> str:
    """The samples the failed chunks hold, per grid point: 'grid point 0: samples 3-9'."""
    from diffbot_interception.studies.run import row_index
    by_point: dict = {}
    for i, lo, hi in all_chunks:
        if i in failed:
            for r in range(lo, hi):
                g, s, _ = row_index(spec, r)
                by_point.setdefault(g, set()).add(s)
    parts = []
    for g, samples in sorted(by_point.items()):
        ordered = sorted(samples)
        spans, start = [], ordered[0]
        for a, b in zip(ordered, ordered[1:] + [None]):
            if b != a + 1:
                spans.append(f'{start}-{a}' if a != start else f'{a}')
                start = b
        parts.append(f'grid point {g} ({spec.grid_points[g] or "all"}): samples {", ".join(spans)}')
    return '; '.join(parts)


def run(args) -> int:
    """Entry of ``diffbot study``; returns the exit code."""
    from diffbot_interception.studies.design import load_spec
    from diffbot_interception.studies.figures import write_figures
    from diffbot_interception.studies.run import chunks, run_dask, run_local
    from diffbot_interception.studies.store import StudyDir, StudyProgress
    from diffbot_interception.studies.summary import build_summary, study_markdown
    spec = load_spec(args.spec)
    stamp = datetime.now(timezone.utc)
    out = args.out or Path('runs') / f'{stamp:%Y%m%dT%H%M%SZ}_study_{args.spec.stem}'
    store = StudyDir(out, spec, args.resume)
    every = chunks(spec)
    done = store.done()
    todo = [c for c in every if c[0] not in done]
    progress = StudyProgress(spec.n_rows, sum(hi - lo for i, lo, hi in every if i in done))
    t0 = time.perf_counter()

    def on_done(index, result):
        store.write_part(index, result)
        progress.update(result['hi'] - result['lo'])

    client, executor, close = _client(args)
    try:
        failed = run_local(spec, todo, on_done) if client is None else run_dask(spec, todo, on_done, client)
    finally:
        progress.close()
        close()
    wall = time.perf_counter() - t0
    if failed:
        print(f'diffbot study: incomplete: {len(failed)} chunks failed, lacking '
              f'{_missing(spec, set(failed), every)}; rerun with --resume --out {out}',
              file=sys.stderr)
        return 1
    rows = store.assemble(len(every))
    timing = {'wall_seconds': wall, 'runs_this_call': sum(hi - lo for _, lo, hi in todo),
              'runs_per_second': sum(hi - lo for _, lo, hi in todo) / wall if wall > 0 else None,
              'executor': executor, 'resumed_chunks': len(done)}
    summary = build_summary(spec, rows, timing)
    figures = write_figures(spec, rows, out / 'figures') if args.figures else []
    from diffbot_interception.tools.results import to_json_value
    (out / 'summary.json').write_text(json.dumps(to_json_value(summary), indent=1) + '\n')
    (out / 'STUDY.md').write_text(study_markdown(summary, figures))
    print(f'{spec.n_rows} runs ({len(todo)} chunks this call) in {wall:.1f} s on {executor}; '
          f'written: {out}/samples.csv, summary.json, STUDY.md' + (', figures/' if figures else ''))
    return 0

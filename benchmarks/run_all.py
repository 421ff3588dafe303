"""Run every ``benchmarks/bench_*.py`` module's ``run()``, print the figures, write bench.json.

Each module returns a list of ``{"name", "value", "unit", "target", "meets"}`` (``meets``
None: a figure without a target).  Each module runs in a fresh process of its own
(see :func:`run_module`).  A module that fails to import or run prints its error and is
recorded as one entry with ``meets`` false; the runner goes on with the others and always
exits 0.

Usage: ``python benchmarks/run_all.py [--out bench.json] [--only NAME ...]``
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
KEYS = ('name', 'value', 'unit', 'target', 'meets')
WALL_TARGET = 300.0  # [s] make bench, every module (issue 25 item 5)


def load_module(path: Path):
    """Import a benchmark module by its path (benchmarks/ is not a package)."""
    spec = importlib.util.spec_from_file_location(f'_bench_{path.stem}', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _clean(value):
    """JSON-safe number: NaN and inf become None."""
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, (int, float)) or hasattr(value, '__float__'):
        value = float(value)
        return value if math.isfinite(value) else None
    return value


def run_module(path: Path) -> list[dict]:
    """The module's entries, or one failing entry describing why it could not run; then
    its wall time with the load average before it (``run_all.<stem>.wall``: where make
    bench's minutes go, issue 25).

    Each module runs in a fresh process of its own (``--child``): a module changes its
    process for its own measurement (bench_controllers pins it to one CPU and sets
    ``NUMBA_NUM_THREADS=1`` at import), and in one shared process every module after it
    ran on one core with one numba thread, its subprocesses (bringup's graphs, Dask's
    workers) too.
    """
    t0, load = time.perf_counter(), os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix='run_all_') as tmp:
        out = Path(tmp) / 'entries.json'
        proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), '--child', str(path),
                               str(out)])
        try:
            entries = json.loads(out.read_text())
        except (OSError, ValueError) as exc:
            print(f'{path.name}: FAILED: its process ended with {proc.returncode} before it '
                  f'wrote its figures ({exc})', file=sys.stderr, flush=True)
            entries = [{'name': f'{path.stem}.error', 'value': None,
                        'unit': f'process exit status {proc.returncode}', 'target': None,
                        'meets': False}]
    entries.append({'name': f'run_all.{path.stem}.wall', 'value': time.perf_counter() - t0,
                    'unit': f's (load average {load:.2f} before)', 'target': None, 'meets': None})
    return entries


def _module_entries(path: Path, t0: float) -> list[dict]:
    try:
        entries = load_module(path).run()
        if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
            raise TypeError(f'run() must return a list of dicts, got {type(entries).__name__}')
        out = []
        for e in entries:
            missing = [k for k in KEYS if k not in e]
            if missing:
                raise KeyError(f'entry {e.get("name")!r} lacks {", ".join(missing)}')
            out.append({k: (_clean(e[k]) if k in ('value', 'target') else e[k]) for k in KEYS})
            if out[-1]['meets'] is not None:  # None: a figure without a target
                out[-1]['meets'] = bool(out[-1]['meets'])
        print(f'{path.name}: {len(out)} figures in {time.perf_counter() - t0:.1f} s', flush=True)
        return out
    except BaseException as exc:  # noqa: B902 - a failing benchmark must not stop the others
        if isinstance(exc, KeyboardInterrupt):
            raise
        print(f'{path.name}: FAILED: {type(exc).__name__}: {exc}', file=sys.stderr, flush=True)
        traceback.print_exc(file=sys.stderr)
        return [{'name': f'{path.stem}.error', 'value': None,
                 'unit': f'{type(exc).__name__}: {exc}'[:200], 'target': None, 'meets': False}]


def _num(x) -> str:
    return f'{x:,.4g}' if isinstance(x, (int, float)) and not isinstance(x, bool) else str(x)


def format_table(entries: list[dict]) -> str:
    """Aligned text table; a target is shown as its module gave it (number or '<= x')."""
    rows = [('name', 'value', 'unit', 'target', 'meets')]
    verdict = {True: 'yes', False: 'NO', None: '-'}
    for e in entries:
        v, t = e['value'], e['target']
        rows.append((str(e['name']), '-' if v is None else _num(v), str(e['unit']),
                     '-' if t is None else _num(t), verdict[e['meets']]))
    widths = [max(len(r[i]) for r in rows) for i in range(5)]
    return '\n'.join('  '.join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows)


def has_run(path: Path) -> bool:
    """True when the module defines ``run()`` at its top level (read, not imported)."""
    import ast
    tree = ast.parse(path.read_text(), filename=str(path))
    return any(isinstance(n, ast.FunctionDef) and n.name == 'run' for n in tree.body)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', type=Path, default=REPO / 'bench.json',
                        help='where to write the JSON list of figures (default: bench.json)')
    parser.add_argument('--only', nargs='*', default=None,
                        help='module stems to run, e.g. bench_simulator (default: all)')
    parser.add_argument('--child', nargs=2, type=Path, metavar=('MODULE', 'OUT'),
                        help=argparse.SUPPRESS)  # one module in this process, figures to OUT
    args = parser.parse_args(argv)
    if args.child:
        module, out = args.child
        out.write_text(json.dumps(_module_entries(module, time.perf_counter())))
        return 0
    paths = sorted(HERE.glob('bench_*.py'))
    if args.only:
        paths = [p for p in paths if p.stem in args.only]
    scripts = [p for p in paths if not has_run(p)]
    for path in scripts:  # scripts of their own (inputs on the command line): not run here
        print(f'{path.name}: a script without run() (it takes its inputs on the command line, '
              'see its docstring): not run by make bench', flush=True)
    paths = [p for p in paths if p not in scripts]
    entries, t0, load = [], time.perf_counter(), os.getloadavg()
    for path in paths:
        entries += run_module(path)
    wall = time.perf_counter() - t0
    entries.append({'name': 'run_all.wall', 'value': wall,
                    'unit': f's, {len(paths)} modules (load average {load[0]:.2f} before, '
                            f'{os.getloadavg()[0]:.2f} after, {os.cpu_count()} cores)',
                    'target': WALL_TARGET, 'meets': wall <= WALL_TARGET if not args.only else None})
    print()
    print(format_table(entries))
    args.out.write_text(json.dumps(entries, indent=2) + '\n')
    failed = sum(e['meets'] is False for e in entries)
    print(f'\n{len(entries)} figures from {len(paths)} modules, {failed} not meeting target; '
          f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

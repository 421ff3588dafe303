"""A study's output directory: what is done (for --resume), samples.csv, progress on stderr.

``DIR/study.json`` names the spec (its digest: what determines the results) and the
chunking; each finished chunk is written atomically to ``DIR/parts/chunk_NNNNN.csv``,
so an interrupted study loses at most the chunks under way and ``--resume`` runs only
the missing ones.  When every chunk is there they are joined, in row order, into
``DIR/samples.csv`` (one row per sample x combo x grid point).
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import sys
import time
from pathlib import Path

from diffbot_interception.core.errors import UsageError
from diffbot_interception.studies.design import NOISE_SEED
from diffbot_interception.studies.run import MEASURES

HEAD = ('row', 'sample', 'grid_point', 'combo')


def columns(spec) -> list:
    """samples.csv columns: row ids, the varied values, the measures."""
    values = list(spec.random) + list(spec.grid)
    if NOISE_SEED not in values and NOISE_SEED not in spec.fixed:
        values.append(NOISE_SEED)
    return list(HEAD) + values + list(MEASURES)


def _cell(value) -> str:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ('nan' if math.isnan(value) else repr(value))
    return str(value)


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(text)
    os.replace(tmp, path)


class StudyDir:
    """The output directory of one study (see the module docstring)."""

    def __init__(self, out, spec, resume: bool):
        self.out, self.spec = Path(out), spec
        self.parts = self.out / 'parts'
        self.columns = columns(spec)
        meta = self.out / 'study.json'
        want = {'digest': spec.digest(), 'spec': str(spec.path), 'rows': spec.n_rows,
                'chunk': spec.chunk}
        if resume:
            if not meta.exists():
                raise UsageError(f'--resume: {self.out} holds no study (no study.json)')
            have = json.loads(meta.read_text())
            if have.get('digest') != want['digest'] or have.get('chunk') != want['chunk']:
                raise UsageError(f'--resume: {self.out} holds another study (its spec or chunk '
                                 'size differs); use another --out')
        elif meta.exists() or (self.parts.exists() and any(self.parts.iterdir())):
            raise UsageError(f'{self.out} already holds a study; pass --resume to continue it, '
                             'or choose another --out')
        self.parts.mkdir(parents=True, exist_ok=True)
        _atomic_write(meta, json.dumps({**want, 'doc': spec.doc}, indent=1, default=str) + '\n')

    def part(self, index: int) -> Path:
        return self.parts / f'chunk_{index:05d}.csv'

    def done(self) -> set:
        """Indices of the chunks already written."""
        return {int(p.stem.split('_')[1]) for p in self.parts.glob('chunk_*.csv')}

    def write_part(self, index: int, result: dict) -> None:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator='\n')
        writer.writerow(self.columns)
        for row in result['rows']:
            writer.writerow([_cell(row[c]) for c in self.columns])
        _atomic_write(self.part(index), buf.getvalue())

    def assemble(self, n_chunks: int) -> list:
        """Join the parts into samples.csv; returns the rows as dicts of typed values."""
        lines, rows = [','.join(self.columns)], []
        for index in range(n_chunks):
            with self.part(index).open() as fh:
                reader = csv.reader(fh)
                header = next(reader)
                for cells in reader:
                    lines.append(','.join(cells))
                    rows.append({k: _parse(v) for k, v in zip(header, cells)})
        _atomic_write(self.out / 'samples.csv', '\n'.join(lines) + '\n')
        return rows


def _parse(text: str):
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


class StudyProgress:
    """A progress bar with rate and ETA on stderr (one line, redrawn at most 5 times a s)."""

    def __init__(self, total: int, done: int = 0, stream=None, width: int = 30):
        self.total, self.done, self.width = total, done, width
        self.start_done, self.t0, self.shown = done, time.monotonic(), 0.0
        self.stream = stream or sys.stderr

    def update(self, n: int) -> None:
        self.done += n
        now = time.monotonic()
        if now - self.shown >= 0.2 or self.done >= self.total:
            self.shown = now
            self._draw(now)

    def _draw(self, now: float) -> None:
        frac = self.done / self.total if self.total else 1.0
        bar = '#' * int(frac * self.width)
        rate = (self.done - self.start_done) / max(now - self.t0, 1e-9)
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        eta_text = f'{eta:.0f} s' if math.isfinite(eta) else '?'
        self.stream.write(f'\rstudy [{bar:<{self.width}}] {self.done}/{self.total} runs '
                          f'{100 * frac:3.0f} %  {rate:,.0f} runs/s  ETA {eta_text}   ')
        self.stream.flush()

    def close(self) -> None:
        self._draw(time.monotonic())
        self.stream.write('\n')
        self.stream.flush()

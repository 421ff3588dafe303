"""Running a study: rows, chunks, one chunk through the batch simulator, local or on Dask.

Row r of a study is (grid point g, sample s, combo c) with
r = (g * samples + s) * n_combos + c; chunks are contiguous ranges of rows of the spec's
``chunk`` size.  A chunk builds each row's config (combo config + the sample's draws +
the grid point), packs it, groups rows that share the timing, the trajectory and, for a path
follower (core.follow_rollout), the follower (one batch each: dt_control, dt_plant, duration
or the reference curve may vary; a batch never mixes followers with each other or with the
tracking laws), runs the compiled simulator without recording, with the path measures
(``path=True``: J_path and PATH_MEASURES for every controller), and reads every measure
from its in-loop stats.
Each run's result depends on its own parameters only, so a chunk gives the same numbers
wherever, in whatever order and with however many threads it runs.
"""
from __future__ import annotations

import math
import os
import time
from typing import Callable, Iterable

import numpy as np

from diffbot_interception.core.errors import UsageError
from diffbot_interception.core.metrics import CHANNELS, SEGMENTS
from diffbot_interception.core.packing import VECTORS, config_vectors
from diffbot_interception.core.params import ConfigError
from diffbot_interception.core.path_cost import stats_path_measures
from diffbot_interception.core.simulate import simulate_vectors
from diffbot_interception.core.timebase import Timing

#: the path measures of a row (core.path_cost.stats_path_measures: every controller's loop
#: accumulates them in a study, path=True)
PATH_MEASURES = ('J_path', 'path_error_mean', 'path_error_p95', 'path_error_max',
                 'progress_deficit', 'time_to_goal', 'saturation_time')
#: the measures of a row, in samples.csv order
MEASURES = (('J_itse_own', 'J_itse_pose', 'T_c', 'T_c_pose')
            + tuple(f'peak_{s}_{c}' for s in SEGMENTS for c in CHANNELS)
            + ('v_peak', 'w_peak', 'v_integral', 'w_integral', 'v_total_variation',
               'w_total_variation', 'energy_tau2_R', 'energy_tau2_L', 'energy_abs_R',
               'energy_abs_L', 'energy_total', 'guard_activations', 'nonfinite_commands',
               'diverged')
            + PATH_MEASURES)


def row_index(spec, r: int) -> tuple:
    """(grid point, sample, combo) indices of row r."""
    g, rem = divmod(r, spec.samples * len(spec.combos))
    s, c = divmod(rem, len(spec.combos))
    return g, s, c


def chunks(spec) -> list:
    """The study's chunks as (index, first row, end row)."""
    n = spec.n_rows
    return [(i, lo, min(lo + spec.chunk, n)) for i, lo in enumerate(range(0, n, spec.chunk))]


def row_values(spec, r: int) -> tuple:
    """(combo, {parameter: value} this row runs with beyond its combo's config)."""
    g, s, c = row_index(spec, r)
    return spec.combos[c], {**spec.draws(s), **spec.grid_points[g]}


def _config_value(cfg, name: str):
    """The value of dotted parameter ``name`` in ``cfg``."""
    section, field = name.split('.', 1)
    return getattr(getattr(cfg, section), field.replace('.', '_'))


def _flat_measures(m: dict, diverged: bool) -> dict:
    """A stats_metrics entry as the MEASURES columns (NaN for none)."""
    out = {k: m[k] for k in ('J_itse_own', 'J_itse_pose', 'T_c', 'T_c_pose')}
    for seg in SEGMENTS:
        for ch in CHANNELS:
            v = m['peak_error'][seg][ch]
            out[f'peak_{seg}_{ch}'] = math.nan if v is None else v
    out.update(m['control_effort'])
    e = m['energy']
    out.update(energy_tau2_R=e['tau2_R'], energy_tau2_L=e['tau2_L'], energy_abs_R=e['abs_power_R'],
               energy_abs_L=e['abs_power_L'], energy_total=e['total'],
               guard_activations=m['guard_activations'], nonfinite_commands=m['nonfinite_commands'],
               diverged=int(diverged))
    return out


def run_chunk(spec, lo: int, hi: int, threads: int | None = None) -> dict:
    """Simulate rows lo..hi-1; ``{'lo', 'hi', 'rows': [{column: value}], 'seconds'}``.

    ``threads=1``: simulate on this thread without the GIL (several chunks at once);
    None: numba's thread pool.
    """
    t0 = time.perf_counter()
    groups: dict = {}
    cfgs = {}
    for r in range(lo, hi):
        combo, values = row_values(spec, r)
        try:
            cfg = combo.config.update(values)
        except ConfigError as exc:
            raise UsageError(f'row {r} ({combo.key}, {values}): {exc}') from None
        cfgs[r] = cfg
        vec = config_vectors(cfg)
        follower = cfg.controller.name if 'FP' in vec else ''  # one loop per follower
        key = (Timing.of(cfg.scenario), vec['TP'].tobytes(), follower)
        groups.setdefault(key, []).append((r, vec))
    rows = {}
    for (timing, _, follower), members in groups.items():
        names = VECTORS + (('FP',) if follower else ())
        batch = {k: np.stack([v[k] for _, v in members]) for k in names}
        batch['TP'] = members[0][1]['TP']
        res = simulate_vectors(batch, timing, record=False, threads=threads, path=True)
        s_end = float(res.path_s[-1])
        for i, (r, _) in enumerate(members):
            combo, values = row_values(spec, r)
            axes = {name: _config_value(cfgs[r], name) for name in spec.grid}  # one_at_a_time
            rows[r] = {'row': r, 'sample': row_index(spec, r)[1], 'grid_point': row_index(spec, r)[0],
                       'combo': combo.key, **axes, **values,
                       **_flat_measures(res.metrics(i, cfgs[r]), bool(res.diverged[i])),
                       **stats_path_measures(res.stats[i], s_end, cfgs[r].metrics.progress_weight,
                                             res.dtc_ns)}
    return {'lo': lo, 'hi': hi, 'rows': [rows[r] for r in range(lo, hi)],
            'seconds': time.perf_counter() - t0}


def run_local(spec, todo: Iterable[tuple], on_done: Callable[[int, dict], None],
              threads: int | None = None) -> list:
    """Run chunks in this process on ``threads`` threads (default: one per core), each
    chunk on one thread without the GIL, so that one chunk's Python set-up overlaps the
    others' simulation; ``on_done`` is called on this thread as chunks finish.  Returns
    the indices of chunks that failed (none: an error here is raised)."""
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
    todo = list(todo)
    n = max(1, min(threads or os.cpu_count() or 1, len(todo) or 1))
    with ThreadPoolExecutor(n) as pool:
        pending, queue = set(), iter(todo)
        futures = {}
        while True:
            while len(pending) < 2 * n:  # a few ahead, not the whole study in memory
                item = next(queue, None)
                if item is None:
                    break
                fut = pool.submit(run_chunk, spec, item[1], item[2], 1)
                futures[fut] = item[0]
                pending.add(fut)
            if not pending:
                return []
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                on_done(futures.pop(fut), fut.result())


def run_dask(spec, todo: list, on_done: Callable[[int, dict], None], client) -> list:
    """Run chunks as Dask tasks (one numba thread each), collecting them as they finish.

    A worker that dies is replaced and its chunks retried by Dask (its allowed
    failures); a chunk that still fails is returned by index so the caller can name
    its rows and ``--resume`` can run it again.
    """
    from distributed import as_completed
    spec_future = client.scatter(spec, broadcast=True)
    futures = {client.submit(run_chunk, spec_future, lo, hi, 1, key=f'study-chunk-{index}-{spec.digest()}',
                             retries=2, pure=False): index for index, lo, hi in todo}
    failed = []
    for future in as_completed(futures):
        index = futures[future]
        if future.status == 'finished':
            on_done(index, future.result())
        elif isinstance(future.exception(), UsageError):
            raise future.exception()  # a row the spec makes invalid: the same exit 2 as locally
        else:  # e.g. KilledWorker after Dask's allowed failures
            failed.append(index)
    return sorted(failed)

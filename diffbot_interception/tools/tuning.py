"""Shared logic of ``diffbot tune`` and ``diffbot reproduce``: bounds, objective, one tune.

A tune minimises J_ITSE (27), or J_path (core.path_cost), of one (strategy, controller) combination over box
bounds on some of the tunables of :mod:`diffbot_interception.core.tunables` with the
MATLAB-style PSO of :mod:`diffbot_interception.core.pso` (paper section 3.5, eq. 28).
The configuration's current values of the tuned names (the paper's gains in
config/paper_circle.yaml) are the first particle of the initial swarm.

Reference: paper section 3.5 and section 4 ("Gain tuning was performed in two
stages"); DESIGN.md section 3 ("PSO", "Cost").
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from diffbot_interception.core import tunables
from diffbot_interception.core.errors import UsageError
from diffbot_interception.core.params import dump_config
from diffbot_interception.core.pso import PSOOptions, PSOResult, particleswarm
from diffbot_interception.core.simulate import VECTOR_OF, batch_vectors, cost

#: the costs a tune minimises: J_ITSE (27) with the strategy's / the pose's heading error, J_path
COSTS = ('own', 'pose', 'path')
#: what each cost is called in reports
COST_LABELS = {'own': 'J_ITSE own', 'pose': 'J_ITSE pose', 'path': 'J_path (cross-track and progress)'}


def cost_variant(cost: Optional[str], controller: str) -> str:
    """The cost of ``--cost`` (itse = own; None: own for a tracking law, path for a follower)."""
    from diffbot_interception.core.spec import FOLLOWERS
    if cost is None:
        return 'path' if controller in FOLLOWERS else 'own'
    return 'own' if cost == 'itse' else cost


def budget_text(cfg, bounds, options, variant: str) -> str:
    """One line on what the tune will cost: one simulation timed here (after compiling),
    times the most simulations the budget allows (PSO's stall stop usually ends sooner)."""
    from diffbot_interception.core._jit import numba
    d = len(bounds.names)
    swarm = options.swarm_size or min(100, 10 * d)
    iters = options.max_iterations or 200 * d
    x = np.clip(current_values(cfg, bounds.names), bounds.lb, bounds.ub)[None, :]
    cost(cfg, bounds.names, x, variant)  # compile or load the loop
    t0 = time.perf_counter()
    cost(cfg, bounds.names, x, variant)
    one = time.perf_counter() - t0
    threads = numba.get_num_threads() if numba is not None else 1
    worst = swarm * (iters + 1) * one
    return (f'budget: one simulation {one:.3g} s; up to {swarm} particles x {iters + 1} iterations '
            f'= {swarm * (iters + 1)} simulations, at most about {_duration(worst)} on one thread '
            f'(up to {threads}x less on {threads} threads if the cores are free; the stall stop '
            f'usually ends it sooner; --swarm, --max-iterations, --stall-iterations bound it)')


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f'{seconds:.0f} s'
    if seconds < 7200:
        return f'{seconds / 60:.0f} min'
    return f'{seconds / 3600:.1f} h'


@dataclass(frozen=True)
class Bounds:
    """Box bounds of a tune: ``names`` (d,) with ``lb``, ``ub`` arrays (d,), lb < ub."""

    names: tuple
    lb: np.ndarray
    ub: np.ndarray

    def text(self) -> str:
        """As given on the command line: ``g1=0:100 g2=0:100``."""
        return ' '.join(f'{n}={lo:g}:{hi:g}' for n, lo, hi in zip(self.names, self.lb, self.ub))

    def as_dict(self) -> dict:
        return {n: [float(lo), float(hi)] for n, lo, hi in zip(self.names, self.lb, self.ub)}


def config_key(name: str, strategy: str, controller: str) -> tuple:
    """``(dotted config key, index or None)`` where tunable ``name`` lives for the
    combination (see :data:`diffbot_interception.core.tunables.TUNABLES`)."""
    try:
        t = tunables.tunable(name)
        return t.config_key(strategy, controller), t.index
    except (ValueError, KeyError) as exc:
        raise UsageError(str(exc) if isinstance(exc, ValueError) else
                         f'{name} has no config key for controller {controller}') from None


def _number(text: str, item: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f'bounds {item!r}: {text!r} is not a number') from None
    if not math.isfinite(value):
        raise UsageError(f'bounds {item!r}: {text!r} is not a finite number')
    return value


def _check_used(name: str, strategy: str, controller: str, item: str) -> None:
    t = tunables.tunable(name)
    if controller not in t.keys:
        used = ', '.join(tunables.used_names(strategy, controller))
        raise UsageError(f'bounds {item!r}: {name} has no effect on controller {controller} '
                         f'(it uses {used})')
    if not t.acts_on(strategy, controller):
        raise UsageError(f'bounds {item!r}: {name} only acts with strategy '
                         f'{" or ".join(t.strategies)}, not {strategy}')


def parse_bounds(items: Optional[Sequence[str]], strategy: str, controller: str) -> Bounds:
    """Bounds from ``NAME=LO:HI`` items (None or empty: the registry's default bounds).

    Raises UsageError naming the item: bad syntax, unknown or repeated name, a name
    the combination does not use, a non-number, ``lo >= hi``, or a bound outside the
    parameter's allowed range (core/spec.py).
    """
    if not items:
        items = [f'{n}={lo:g}:{hi:g}' for n, (lo, hi) in tunables.default_bounds(controller).items()]
    names, lb, ub = [], [], []
    for item in items:
        name, eq, rng = item.partition('=')
        lo_text, colon, hi_text = rng.partition(':')
        if not (eq and colon) or not name:
            raise UsageError(f'bounds {item!r}: expected NAME=LO:HI, e.g. g1=0:100')
        if name not in tunables.BY_NAME:
            raise UsageError(f'bounds {item!r}: unknown parameter {name!r}; '
                             f'allowed: {", ".join(tunables.NAMES)}')
        if name in names:
            raise UsageError(f'bounds {item!r}: {name} given twice')
        _check_used(name, strategy, controller, item)
        lo, hi = _number(lo_text, item), _number(hi_text, item)
        if lo >= hi:
            raise UsageError(f'bounds {item!r}: lower bound {lo:g} must be below upper bound {hi:g}')
        spec = tunables.tunable(name).spec(strategy, controller)
        if (spec.lo is not None and lo < spec.lo) or (spec.hi is not None and hi > spec.hi):
            raise UsageError(f'bounds {item!r}: {name} ({spec.name}) must lie in {spec.range_text()}')
        names.append(name)
        lb.append(lo)
        ub.append(hi)
    return Bounds(tuple(names), np.array(lb), np.array(ub))


def bound_notes(bounds: Bounds, x: Sequence[float], strategy: str = '', controller: str = '',
                rel: float = 1e-3) -> list[str]:
    """A line per tuned value within ``rel`` of the bound width from a bound: the cost may
    fall further beyond it, so the user sees the box decided, not the swarm.  T_h at its upper
    bound on a circle is the constant curvature's doing (a farther aim point on the tangent
    keeps helping there and hurts at corners: README "The horizon's bound").  With
    ``strategy`` and ``controller`` a bound at the end of the parameter's allowed range says so
    (nothing to widen)."""
    notes = []
    for name, lo, hi, value in zip(bounds.names, bounds.lb, bounds.ub, x):
        tol = rel * (hi - lo)
        side = 'upper' if value >= hi - tol else 'lower' if value <= lo + tol else None
        if side is None:
            continue
        why = (' (on a circle the cost keeps falling with the horizon; on a path with corners a '
               'longer one cuts them: README "The horizon\'s bound")'
               if (name, side) == ('T_h', 'upper') else '')
        end = None
        if strategy and controller:  # the bound is where the parameter's allowed range ends
            spec = tunables.tunable(name).spec(strategy, controller)
            end = spec.lo if side == 'lower' else spec.hi
        if end is not None and (lo if side == 'lower' else hi) == end:
            notes.append(f'note: {name} = {value:.4g} is at its {side} bound ({name}={lo:g}:{hi:g}), '
                         f"the end of {spec.name}'s allowed range ({spec.range_text()})")
            continue
        notes.append(f'note: {name} = {value:.4g} is at its {side} bound ({name}={lo:g}:{hi:g}): '
                     f'the cost may fall further beyond it; widen --bounds to see{why}')
    return notes


def current_values(cfg, names: Sequence[str]) -> np.ndarray:
    """The values (d,) the simulator uses for ``names`` under ``cfg`` (its packed vectors)."""
    vec = batch_vectors(cfg)
    return np.array([vec[VECTOR_OF[t.vector]][0, t.slot] for t in map(tunables.tunable, names)])


def apply_values(cfg, names: Sequence[str], values: Sequence[float]):
    """A copy of ``cfg`` with ``values`` placed at the config keys of ``names`` (validated)."""
    flat = cfg.flat()
    updates = {}
    for name, value in zip(names, values):
        key, index = config_key(name, cfg.strategy.name, cfg.controller.name)
        if index is None:
            updates[key] = float(value)
        else:
            pair = list(updates.get(key, flat[key]))
            pair[index] = float(value)
            updates[key] = pair
    return cfg.replace(**updates)


def combo_config(cfg, strategy: str, controller: str, perturb: Optional[bool] = None,
                 duration: Optional[float] = None):
    """``cfg`` with strategy.name, controller.name and optionally perturbation/duration set."""
    over = {'strategy.name': strategy, 'controller.name': controller}
    if perturb is not None:
        over['perturbation.enabled'] = bool(perturb)
    if duration is not None:
        over['scenario.duration'] = float(duration)
    return cfg.replace(**over)


class Objective:
    """Batch objective ``X (n, d) -> J (n,)`` of PSO, counting simulations and time."""

    def __init__(self, cfg, names: Sequence[str], variant: str = 'own'):
        if variant not in COSTS:
            raise UsageError(f"cost variant must be one of {', '.join(COSTS)}, got {variant!r}")
        self.cfg, self.names, self.variant = cfg, tuple(names), variant
        self.simulations, self.seconds = 0, 0.0

    def __call__(self, X: np.ndarray) -> np.ndarray:
        start = time.perf_counter()
        J = cost(self.cfg, self.names, X, self.variant)
        self.seconds += time.perf_counter() - start
        self.simulations += X.shape[0]
        return J


class TuneProgress:
    """PSO callback printing one progress line to ``stream`` (default stderr).

    On a terminal the line is rewritten in place; otherwise a line is printed at most
    every ``every`` seconds, plus the last one (:meth:`close`).
    """

    def __init__(self, label: str, max_iterations: int, stream=None, every: float = 1.0):
        self.label, self.max_iterations, self.every = label, max_iterations, every
        self.stream = stream if stream is not None else sys.stderr
        self.tty = hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.start, self.last_print, self.line = time.perf_counter(), -math.inf, ''

    def __call__(self, state) -> bool:
        elapsed = time.perf_counter() - self.start
        rate = state.evaluations / elapsed if elapsed > 0 else 0.0
        self.line = (f'{self.label}: it {state.iteration:>4d}/{self.max_iterations}  '
                     f'best J {state.best_cost:.6g}  W {state.inertia:.3g}  '
                     f'N {state.neighbourhood_size:>3d}  stall {state.stall_counter:>2d}  '
                     f'sims {state.evaluations}  {rate:.0f} sims/s')
        if self.tty:
            self.stream.write('\r' + self.line + '\x1b[K')
            self.stream.flush()
        elif elapsed - self.last_print >= self.every:
            self.last_print = elapsed
            print(self.line, file=self.stream, flush=True)
        return False

    def close(self) -> None:
        if self.tty:
            self.stream.write('\n')
        elif self.line:
            print(self.line, file=self.stream, flush=True)
        self.stream.flush()


@dataclass(frozen=True)
class TuneOutcome:
    """One tune: best ``x`` (d,) of ``bounds.names`` with cost ``fun`` (``variant``),
    the ``start`` point (config values, clipped into bounds), the PSO result, wall
    ``seconds`` and ``cfg`` (the tuning config with ``x`` applied)."""

    bounds: Bounds
    x: np.ndarray
    fun: float
    variant: str
    start: np.ndarray
    result: PSOResult
    seconds: float
    cfg: object

    @property
    def values(self) -> dict:
        return {n: float(v) for n, v in zip(self.bounds.names, self.x)}

    @property
    def sims_per_second(self) -> float:
        return self.result.evaluations / self.seconds if self.seconds > 0 else 0.0


def pso_options(n_dims: int, swarm: Optional[int] = None, max_iterations: Optional[int] = None,
                stall_iterations: Optional[int] = None) -> PSOOptions:
    """PSOOptions with MATLAB's defaults where an argument is None (UsageError if invalid)."""
    kw = {'swarm_size': swarm, 'max_iterations': max_iterations}
    if stall_iterations is not None:
        kw['max_stall_iterations'] = stall_iterations
    try:
        return PSOOptions(**kw)
    except ValueError as exc:
        text = str(exc)
        for field, flag in (('swarm_size', '--swarm'), ('max_iterations', '--max-iterations'),
                            ('max_stall_iterations', '--stall-iterations')):
            text = text.replace(f'PSOOptions.{field} must be', f'{flag} must be')
        raise UsageError(text.replace('None or an integer', 'an integer')) from None


def run_tune(cfg, bounds: Bounds, *, variant: str = 'own', seed=0,
             options: Optional[PSOOptions] = None, progress_label: Optional[str] = None,
             stream=None) -> TuneOutcome:
    """Tune ``bounds.names`` of ``cfg``'s combination (cfg as it is: perturbation,
    duration); the config's own values, clipped into the bounds, seed the swarm."""
    options = options or PSOOptions()
    d = len(bounds.names)
    max_iter = options.max_iterations or 200 * d
    objective = Objective(cfg, bounds.names, variant)
    start = np.clip(current_values(cfg, bounds.names), bounds.lb, bounds.ub)
    progress = TuneProgress(progress_label, max_iter, stream) if progress_label else None
    t0 = time.perf_counter()
    try:
        result = particleswarm(objective, bounds.lb, bounds.ub, options=options, seed=seed,
                               initial_swarm=start[None, :], callback=progress)
    finally:
        if progress is not None:
            progress.close()
    seconds = time.perf_counter() - t0
    if not math.isfinite(result.fun):
        raise UsageError(f'every simulation diverged within bounds {bounds.text()}')
    return TuneOutcome(bounds, result.x.copy(), float(result.fun), variant, start, result,
                       seconds, apply_values(cfg, bounds.names, result.x))


def write_params(cfg, path, header: Sequence[str] = ()) -> Path:
    """Write ``cfg`` as a ROS params YAML (``bringup --config`` reads it) with ``header``
    lines as comments on top."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    dump_config(cfg, path)
    comments = ''.join(f'# {line}\n' for line in header)
    path.write_text(comments + path.read_text())
    return path

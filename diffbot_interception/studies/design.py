"""The study specification (``diffbot study SPEC.yaml``): reading, checking, the draws.

A spec is a YAML mapping::

    base: config/paper_circle.yaml        # params file (relative to the spec, or the cwd)
    combos:                               # each combination, its gains from base or config:
      - {strategy: interception, controller: fosmc}
      - {strategy: reference, controller: fosmc, config: tuned_reference.yaml}
      - {controller: rpp}                 # a path follower: no strategy applies
    samples: 300                          # Monte Carlo draws (>= 1)
    seed: 11
    vary:                                 # any parameter of the table (core.spec.SPECS)
      perturbation.v_amp: {uniform: [0.0, 6.0]}
      plant.mass_scale: {normal: [1.0, 0.1]}    # mean, std; clipped to the parameter's range
      plant.model: {choice: [torque, velocity_lag]}
      dynamics.k_v: {grid: [35, 50, 100]}       # grid points multiply the samples
    set: {scenario.duration: 8}           # fixed overrides
    design: product                       # grid points: the product of the grid axes, or
                                          # one_at_a_time (each axis alone, the others at base)
    chunk: 250                            # runs per chunk (resume granularity; optional)
    report: {...}                         # the measures reported and compared (.compare)

Every error is a :class:`~diffbot_interception.core.errors.UsageError` of one line
naming the key.  Draws are a function of (seed, sample index) only, so every
combination and grid point sees the same values (common random numbers, a paired
design) and a sample's values do not depend on chunking, order or machine.
"""
from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from diffbot_interception.core.combos import combo_key
from diffbot_interception.core.errors import UsageError
from diffbot_interception.core.params import ConfigError, check_value, config_from_flat, load_config
from diffbot_interception.core.spec import CONTROLLERS, FOLLOWERS, SPEC_BY_NAME, STRATEGIES, TRACKING_LAWS

DISTRIBUTIONS = ('uniform', 'normal', 'choice', 'grid')
TOP_KEYS = ('base', 'combos', 'samples', 'seed', 'vary', 'set', 'design', 'chunk', 'report')
DESIGNS = ('product', 'one_at_a_time')
DEFAULT_CHUNK = 250
#: the derived per-sample noise seed (unless the spec sets or varies sensing.seed)
NOISE_SEED = 'sensing.seed'
#: a waypoints file: under ``set`` or on a grid it is found from the spec's folder first
FILE_KEY = 'path.file'


@dataclass(frozen=True)
class Combo:
    """One combination: its key, strategy, controller and the config it runs (gains)."""

    key: str
    strategy: str
    controller: str
    config: Any

    def __reduce__(self):
        # the config's section classes are generated, so it travels (to Dask workers) flat
        return _combo_from_flat, (self.key, self.strategy, self.controller, self.config.flat())


def _combo_from_flat(key, strategy, controller, flat) -> Combo:
    return Combo(key, strategy, controller, config_from_flat(flat))


@dataclass(frozen=True)
class StudySpec:
    """A checked spec: combos, random and grid axes, fixed overrides, and its source."""

    path: Path
    combos: tuple
    samples: int
    seed: int
    random: dict      # {name: (distribution, values)}
    grid: dict        # {name: [values]}
    fixed: dict       # {name: value}
    chunk: int
    doc: dict         # the spec as read, for study.json and the resume check
    design: str = 'product'
    report: dict = dataclasses.field(default_factory=dict)  # checked ``report`` (.compare)

    @property
    def grid_points(self) -> list:
        """Every grid point as ``{name: value}``, in the spec's order (one empty point).

        ``product``: every combination of the axes; ``one_at_a_time``: each value of each
        axis alone (the other axes keep the combo's config value).
        """
        if self.design == 'one_at_a_time' and self.grid:
            return [{name: v} for name, values in self.grid.items() for v in values]
        names = list(self.grid)
        return [dict(zip(names, values)) for values in itertools.product(*self.grid.values())]

    @property
    def n_rows(self) -> int:
        """Runs of the study: samples x combos x grid points."""
        return self.samples * len(self.combos) * len(self.grid_points)

    def digest(self) -> str:
        """A hash of what determines the results (for --resume)."""
        return hashlib.sha256(json.dumps(self.doc, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def draws(self, sample: int) -> dict:
        """The random values of sample ``sample``: a function of (seed, sample) only."""
        rng = np.random.default_rng([self.seed, sample])
        out = {}
        for name, (dist, values) in self.random.items():
            spec = SPEC_BY_NAME[name]
            if dist == 'uniform':
                v = float(rng.uniform(values[0], values[1]))
            elif dist == 'normal':
                v = float(np.clip(rng.normal(values[0], values[1]), *_range(spec)))
            else:
                v = values[int(rng.integers(len(values)))]
            out[name] = int(round(v)) if spec.kind == 'int' and dist != 'choice' else v
        if NOISE_SEED not in self.random and NOISE_SEED not in self.fixed and NOISE_SEED not in self.grid:
            out[NOISE_SEED] = int(np.random.SeedSequence([self.seed, sample, 1]).generate_state(1)[0]
                                  & 0x7FFFFFFF)
        return out


def _range(spec) -> tuple:
    return (-np.inf if spec.lo is None else spec.lo, np.inf if spec.hi is None else spec.hi)


def _fail(key: str, msg: str):
    raise UsageError(f'spec key {key!r}: {msg}')


def _param(key: str, where: str):
    spec = SPEC_BY_NAME.get(key)
    if spec is None:
        _fail(f'{where}.{key}', 'unknown parameter (see the README parameter table)')
    if spec.section == 'ros' or spec.kind == 'float_array':
        _fail(f'{where}.{key}', 'not a parameter the simulator uses per run '
              '(ros.* and gain lists cannot vary; give a combo its own config: instead)')
    return spec


def _value(key: str, spec, value):
    try:
        return check_value(spec, value)
    except ConfigError as exc:
        _fail(key, str(exc))


def _axis(key: str, body) -> tuple:
    """(distribution, values) of one ``vary`` entry, checked against the spec range."""
    spec = _param(key.split('.', 1)[1], 'vary')
    if not isinstance(body, dict) or len(body) != 1 or next(iter(body)) not in DISTRIBUTIONS:
        _fail(key, f'give one distribution: {{uniform|normal: [a, b]}}, {{choice|grid: [...]}}; got {body!r}')
    dist, values = next(iter(body.items()))
    if not isinstance(values, list) or not values:
        _fail(f'{key}.{dist}', f'needs a non-empty list, got {values!r}')
    if dist in ('uniform', 'normal'):
        numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        if spec.kind not in ('float', 'int') or len(values) != 2 or not numbers:
            _fail(f'{key}.{dist}', f'needs [a, b] (numbers) for a numeric parameter, got {values!r}')
        a = _value(f'{key}.{dist}', spec, values[0])
        b = _value(f'{key}.{dist}', spec, values[1]) if dist == 'uniform' else float(values[1])
        if dist == 'uniform' and not a <= b:
            _fail(f'{key}.uniform', f'needs low <= high, got {values!r}')
        if dist == 'normal' and not b > 0:
            _fail(f'{key}.normal', f'needs [mean, std] with std > 0, got {values!r}')
        return dist, [a, b]
    return dist, [_value(f'{key}.{dist}', spec, v) for v in values]


def _combo_names(key: str, body) -> tuple:
    """(strategy, controller) of a combo entry: a tracking law needs a strategy, a path
    follower has none (it is run with the base config's, which it does not read)."""
    if not isinstance(body, dict) or 'controller' not in body or \
            set(body) - {'strategy', 'controller', 'config'}:
        _fail(key, f'needs {{strategy, controller[, config]}} ({{controller[, config]}} for a path '
              f'follower), got {body!r}')
    controller = body['controller']
    if controller not in CONTROLLERS:
        _fail(f'{key}.controller', f'{controller!r} does not exist; allowed: {", ".join(CONTROLLERS)}')
    if controller in FOLLOWERS:
        if 'strategy' in body:
            _fail(f'{key}.strategy', f'{controller} is a path follower: the strategies apply to the '
                  f'trajectory-tracking laws ({", ".join(TRACKING_LAWS)}) only; leave it out')
        return None, controller
    if body.get('strategy') not in STRATEGIES:
        _fail(f'{key}.strategy', f'{body.get("strategy")!r} does not exist; allowed: {", ".join(STRATEGIES)}')
    return body['strategy'], controller


def _combo(i: int, body, base_cfg, root: Path, fixed: dict) -> Combo:
    key = f'combos[{i}]'
    strategy, controller = _combo_names(key, body)
    cfg = base_cfg
    if 'config' in body:
        cfg = _load(f'{key}.config', body['config'], root)
    strategy = strategy or cfg.strategy.name
    try:
        cfg = cfg.update({**fixed, 'strategy.name': strategy, 'controller.name': controller})
    except ConfigError as exc:
        _fail('set', str(exc))
    return Combo(combo_key(strategy, controller), strategy, controller, cfg)


def _load(key: str, name, root: Path):
    if not isinstance(name, str):
        _fail(key, f'needs a file name, got {name!r}')
    path = Path(name)
    if not path.is_absolute() and not path.exists() and (root / path).exists():
        path = root / path
    try:
        return load_config(path)
    except ConfigError as exc:
        _fail(key, str(exc))


def _file(root: Path, name):
    """A ``path.file`` value relative to the spec's folder, as an absolute name (else as given)."""
    if name and not Path(name).is_absolute() and (root / name).exists():
        return str((root / name).resolve())
    return name


def _files_from(root: Path, values: dict) -> dict:
    """``set`` or the grid with ``path.file`` (waypoint files) found from the spec's folder."""
    out = dict(values)
    if FILE_KEY in out:
        out[FILE_KEY] = ([_file(root, v) for v in out[FILE_KEY]] if isinstance(out[FILE_KEY], list)
                         else _file(root, out[FILE_KEY]))
    return out


def load_spec(path) -> StudySpec:
    """Read and check a spec file; UsageError naming the key on any problem."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise UsageError(f'cannot read spec {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        raise UsageError(f'{path}: not valid YAML: {str(exc).splitlines()[0]}') from None
    if not isinstance(doc, dict):
        raise UsageError(f'{path}: a study spec is a mapping with keys {", ".join(TOP_KEYS)}')
    for key in doc:
        if key not in TOP_KEYS:
            _fail(str(key), f'unknown key; allowed: {", ".join(TOP_KEYS)}')
    for key in ('base', 'combos', 'samples'):
        if key not in doc:
            _fail(key, 'missing')
    samples, seed, chunk = doc['samples'], doc.get('seed', 0), doc.get('chunk', DEFAULT_CHUNK)
    for key, value, lo in (('samples', samples, 1), ('seed', seed, 0), ('chunk', chunk, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            _fail(key, f'needs an integer >= {lo}, got {value!r}')
    fixed = {}
    for key, value in (doc.get('set') or {}).items():
        fixed[key] = _value(f'set.{key}', _param(key, 'set'), value)
    vary = doc.get('vary') or {}
    if not isinstance(vary, dict):
        _fail('vary', f'needs a mapping of parameter: distribution, got {vary!r}')
    random, grid = {}, {}
    for name, body in vary.items():
        dist, values = _axis(f'vary.{name}', body)
        if name in fixed:
            _fail(f'vary.{name}', 'is also under set')
        (grid.__setitem__(name, values) if dist == 'grid' else random.__setitem__(name, (dist, values)))
    fixed, grid = _files_from(path.parent, fixed), _files_from(path.parent, grid)
    combos = doc['combos']
    if not isinstance(combos, list) or not combos:
        _fail('combos', f'needs a non-empty list, got {combos!r}')
    base = _load('base', doc['base'], path.parent)
    built = tuple(_combo(i, c, base, path.parent, fixed) for i, c in enumerate(combos))
    if len({c.key for c in built}) != len(built):
        _fail('combos', 'a combination is listed twice')
    design = doc.get('design', 'product')
    if design not in DESIGNS:
        _fail('design', f'{design!r}; allowed: {", ".join(DESIGNS)}')
    from diffbot_interception.studies.compare import check_report
    from diffbot_interception.studies.run import MEASURES
    from diffbot_interception.studies.stats import DERIVED
    report = check_report(doc.get('report'), [c.key for c in built], list(MEASURES) + list(DERIVED))
    spec = StudySpec(path, built, samples, seed, random, grid, fixed, chunk, doc, design, report)
    _check_one_sample(spec)
    return spec


def _check_one_sample(spec: StudySpec) -> None:
    """Apply sample 0 at every grid point to every combo, so that a cross-key rule
    (dt_control a multiple of dt_plant, t_end >= t_start) fails now, naming the key."""
    for point in spec.grid_points:
        for combo in spec.combos:
            try:
                combo.config.update({**spec.draws(0), **point})
            except ConfigError as exc:
                raise UsageError(f'spec key \'vary\': {exc}') from None

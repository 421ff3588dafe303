"""A parameter table per path-following controller, and the packer that checks it.

Each controller of issue 24 (:mod:`.rpp`, :mod:`.graceful`, :mod:`.mppi`) declares its
parameters once, as a tuple of :class:`Param` in slot order: Nav2's name and default,
unit, allowed range and meaning.  :func:`pack` turns overrides into the packed float64
vector the numba kernels read (slot i holds ``table[i]``); booleans are 0.0/1.0, integers
are stored as floats.  The same tables can later feed ``core/spec.py`` (one row each).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np


@dataclass(frozen=True)
class Param:
    """One parameter: ``kind`` is float, int or bool; [lo, hi] is the allowed range."""

    name: str
    default: float
    unit: str
    description: str
    lo: float = -math.inf
    hi: float = math.inf
    kind: str = 'float'

    def range_text(self) -> str:
        if self.kind == 'bool':
            return 'true | false'
        return f'[{self.lo:g}, {self.hi:g}]'


def slots(table) -> dict:
    """``{name: slot}`` of a table."""
    return {p.name: i for i, p in enumerate(table)}


def _value(p: Param, value, who: str) -> float:
    if p.kind == 'bool':
        if not isinstance(value, (bool, np.bool_)) and value not in (0, 1):
            raise ValueError(f'{who}.{p.name} must be true or false, got {value!r}')
        return 1.0 if value else 0.0
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{who}.{p.name} must be a number in {p.range_text()} [{p.unit}], '
                         f'got {value!r}') from None
    if p.kind == 'int' and x != math.floor(x):
        raise ValueError(f'{who}.{p.name} must be an integer in {p.range_text()}, got {value!r}')
    if not (math.isfinite(x) and p.lo <= x <= p.hi):
        raise ValueError(f'{who}.{p.name} = {value!r} is out of range; allowed '
                         f'{p.range_text()} [{p.unit}]')
    return x


def pack(table, who: str, overrides: Mapping | None = None) -> np.ndarray:
    """The packed vector of ``table`` with ``overrides`` ({name: value}) applied.

    Raises ValueError naming ``who.<name>`` for an unknown name or a value out of range.
    """
    overrides = dict(overrides or {})
    known = slots(table)
    unknown = sorted(set(overrides) - set(known))
    if unknown:
        raise ValueError(f'{who}: unknown parameter(s) {", ".join(unknown)}; known: '
                         f'{", ".join(known)}')
    out = np.empty(len(table), dtype=np.float64)
    for i, p in enumerate(table):
        out[i] = _value(p, overrides.get(p.name, p.default), who)
    return out

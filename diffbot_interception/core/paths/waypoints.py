"""Waypoints of a path: read from a file, cleaned, thinned, and two test shapes.

Arrays are ``(n, 2)`` rows of (x [m], y [m]) or ``(n, 3)`` rows of (x, y, yaw [rad]).
The yaw column is read and kept but not used for timing: the reference's heading is the
tangent of the curve through the points (see :mod:`.path`).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

#: consecutive waypoints closer than this [m] are one point
REPEAT_TOL = 1e-6
#: a spline is fitted through at most this many knots (longer inputs are thinned)
MAX_KNOTS = 4000


class PathError(ValueError):
    """A path that cannot be read, parsed or timed; the message is one line."""


def read_waypoints(path) -> np.ndarray:
    """Waypoints ``(n, 2)`` or ``(n, 3)`` from a ``path.file`` (CSV or YAML).

    CSV (``.csv``): a header line naming the columns (``x,y`` or ``x,y,yaw``; ``theta``
    is taken for ``yaw``, other columns are ignored), then one waypoint a line; blank
    lines and lines starting with ``#`` are skipped; a file whose first line is numeric
    is read as headerless ``x,y[,yaw]``.
    YAML (``.yaml``, ``.yml``): a list of ``[x, y]`` / ``[x, y, yaw]`` rows (or mappings
    with keys x, y[, yaw]), the same list under ``poses:``, or ``{x: [...], y: [...]}``
    with an optional ``yaw: [...]``.

    Raises
    ------
    PathError
        naming the file and the line or row that cannot be read or parsed.
    """
    p = Path(path).expanduser()
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise PathError(f'cannot read waypoints {p}: {getattr(exc, "strerror", None) or exc}') from None
    suffix = p.suffix.lower()
    if suffix == '.csv':
        rows = _parse_csv(text, p)
    elif suffix in ('.yaml', '.yml'):
        rows = _parse_yaml(text, p)
    else:
        raise PathError(f'{p}: unknown waypoint file type {suffix!r} (allowed: .csv, .yaml, .yml)')
    if not rows:
        raise PathError(f'{p}: no waypoints (empty path)')
    return np.array(rows, dtype=np.float64)


def _floats(fields):
    try:
        return [float(f) for f in fields]
    except ValueError:
        return None


def _parse_csv(text: str, p: Path) -> list:
    lines = [(i + 1, ln.strip()) for i, ln in enumerate(text.splitlines())]
    lines = [(i, ln) for i, ln in lines if ln and not ln.startswith('#')]
    if not lines:
        return []
    first_no, first = lines[0]
    names = [f.strip().lower() for f in first.split(',')]
    if _floats(names) is not None:
        cols, width = list(range(len(names))), len(names)
        if width not in (2, 3):
            raise PathError(f'{p}:{first_no}: expected x,y or x,y,yaw, got {len(names)} values')
    else:
        names = ['yaw' if n == 'theta' else n for n in names]
        if 'x' not in names or 'y' not in names:
            raise PathError(f'{p}:{first_no}: header must name columns x and y (and optionally yaw), '
                            f'got {first[:60]!r}')
        cols = [names.index(n) for n in ('x', 'y', 'yaw') if n in names]
        width, lines = len(names), lines[1:]
    rows = []
    for no, ln in lines:
        values = _floats(ln.split(','))
        if values is None or len(values) != width:
            raise PathError(f'{p}:{no}: expected {width} comma-separated numbers, got {ln[:60]!r}')
        rows.append([values[c] for c in cols])
    return rows


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _parse_yaml(text: str, p: Path) -> list:
    loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
    try:
        doc = yaml.load(text, Loader=loader)
    except yaml.YAMLError as exc:
        raise PathError(f'{p}: not valid YAML: {str(exc).splitlines()[0]}') from None
    if doc is None:
        return []
    where = 'row'
    if isinstance(doc, dict) and 'poses' in doc:
        doc, where = doc['poses'], 'poses'
    elif isinstance(doc, dict) and 'x' in doc and 'y' in doc:
        cols = [doc[k] for k in ('x', 'y', 'yaw') if k in doc]
        if not all(isinstance(c, list) and len(c) == len(cols[0]) for c in cols):
            raise PathError(f'{p}: x, y (and yaw) must be lists of the same length')
        doc = [list(r) for r in zip(*cols)]
    if not isinstance(doc, list):
        raise PathError(f'{p}: expected a list of [x, y(, yaw)] rows, {{poses: [...]}} '
                        f'or {{x: [...], y: [...]}}, got {type(doc).__name__}')
    rows = []
    for i, row in enumerate(doc):
        if isinstance(row, dict) and 'x' in row and 'y' in row:
            row = [row[k] for k in ('x', 'y', 'yaw') if k in row]
        if not (isinstance(row, (list, tuple)) and len(row) in (2, 3) and all(map(_number, row))):
            raise PathError(f'{p}: {where}[{i}]: expected [x, y] or [x, y, yaw] numbers, '
                            f'got {str(row)[:60]}')
        if rows and len(row) != len(rows[0]):
            raise PathError(f'{p}: {where}[{i}]: has {len(row)} values, {where}[0] has {len(rows[0])}')
        rows.append([float(v) for v in row])
    return rows


def clean_waypoints(points, tol: float = REPEAT_TOL) -> tuple[np.ndarray, list[str]]:
    """Waypoints without non-finite rows and repeated points, and a warning for each kind.

    Parameters
    ----------
    points : array_like, (n, 2) or (n, 3)
        x [m], y [m] (, yaw [rad]) rows, e.g. the poses of a nav_msgs/Path.
    tol : float
        consecutive points closer than this [m] are one point (the first is kept).

    Returns
    -------
    points : ndarray (k, 2) or (k, 3), k >= 2
    warnings : list of str, one line per kind of row dropped (row numbers count from 0)

    Raises
    ------
    PathError
        for an empty path, no finite row, or fewer than 2 distinct points (one pose).
    """
    try:
        pts = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise PathError(f'waypoints must be numbers, (n, 2) or (n, 3) rows of x, y[, yaw], '
                        f'got {str(points)[:60]}') from None
    if pts.ndim != 2 or pts.shape[1] not in (2, 3):
        raise PathError(f'waypoints must be (n, 2) or (n, 3) rows of x, y[, yaw], got shape {pts.shape}')
    n = pts.shape[0]
    if n == 0:
        raise PathError('empty path: no waypoints')
    warnings = []
    index = np.flatnonzero(np.isfinite(pts).all(axis=1))
    if index.size < n:
        bad = np.setdiff1d(np.arange(n), index)
        warnings.append(f'dropped {bad.size} of {n} waypoints with non-finite values (first: row {bad[0]})')
    if index.size == 0:
        raise PathError(f'empty path: all {n} waypoints have non-finite values')
    dropped = []
    while index.size > 1:
        close = np.hypot(*np.diff(pts[index, :2], axis=0).T) < tol
        if not close.any():
            break
        dropped.append(index[1:][close])
        index = np.concatenate((index[:1], index[1:][~close]))
    if dropped:
        rep = np.sort(np.concatenate(dropped))
        warnings.append(f'dropped {rep.size} repeated waypoints closer than {tol:g} m to the previous one '
                        f'(first: row {rep[0]})')
    if index.size < 2:
        raise PathError(f'one pose: a path needs at least 2 distinct waypoints, got {n} rows '
                        f'and {index.size} distinct finite point')
    return pts[index], warnings


def thin_waypoints(points: np.ndarray, max_knots: int = MAX_KNOTS) -> np.ndarray:
    """At most ``max_knots`` of the rows of ``points``, evenly spread in arc length.

    The kept rows are original waypoints (the first and the last always), the ones
    nearest to ``max_knots`` equally spaced arc lengths along the polyline, so that the
    spline's cost stays bounded for very long inputs (100,000 poses).
    """
    n = points.shape[0]
    if n <= max_knots:
        return points
    s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(points[:, :2], axis=0).T))))
    target = np.linspace(0.0, s[-1], max_knots)
    idx = np.clip(np.searchsorted(s, target), 1, n - 1)
    idx -= (target - s[idx - 1]) < (s[idx] - target)
    idx = np.unique(np.concatenate(([0], idx, [n - 1])))
    return points[idx]


def rounded_rectangle(width: float, height: float, radius: float, n: int = 400) -> np.ndarray:
    """n points ``(n, 2)`` evenly spaced in arc length around a rounded rectangle [m].

    Centred on the origin, counter-clockwise, closed (the last point is the first):
    starts at the left end of the bottom straight heading +x; straights of
    width - 2 radius and height - 2 radius joined by quarter arcs of ``radius``.
    """
    if not (width > 0 and height > 0 and math.isfinite(width) and math.isfinite(height)):
        raise PathError(f'rounded_rectangle: width and height must be finite and > 0 [m], got {width}, {height}')
    if not 0 < radius <= min(width, height) / 2:
        raise PathError(f'rounded_rectangle: radius must be in (0, {min(width, height) / 2:g}] [m], got {radius}')
    if n < 8:
        raise PathError(f'rounded_rectangle: n must be >= 8, got {n}')
    a, b, r = width / 2 - radius, height / 2 - radius, radius
    q = math.pi * r / 2
    # (length [m], x, y, angle): a straight's start point and heading, an arc's centre and start angle
    pieces = [(2 * a, -a, -b - r, 0.0), (q, a, -b, -math.pi / 2), (2 * b, a + r, -b, math.pi / 2),
              (q, a, b, 0.0), (2 * a, a, b + r, math.pi), (q, -a, b, math.pi / 2),
              (2 * b, -a - r, b, -math.pi / 2), (q, -a, -b, math.pi)]
    s = np.linspace(0.0, sum(p[0] for p in pieces), n)
    out = np.empty((n, 2))
    start = 0.0
    for k, (length, cx, cy, ang) in enumerate(pieces):
        sel = (s >= start) & (s <= start + length + 1e-12)
        d = s[sel] - start
        if k % 2 == 0:  # straight from (cx, cy) along heading ang
            out[sel, 0], out[sel, 1] = cx + d * math.cos(ang), cy + d * math.sin(ang)
        else:  # quarter arc about (cx, cy) from angle ang, counter-clockwise
            out[sel, 0], out[sel, 1] = cx + r * np.cos(ang + d / r), cy + r * np.sin(ang + d / r)
        start += length
    out[-1] = out[0]
    return out


def lemniscate(a: float, n: int = 400) -> np.ndarray:
    """n points ``(n, 2)`` of Bernoulli's lemniscate of half-width ``a`` [m], closed.

    x = a cos u / (1 + sin^2 u), y = a sin u cos u / (1 + sin^2 u) for u from -pi/2 to
    3 pi/2: starts at the crossing (the origin) heading -45 degrees, curvature 3 r / a^2
    at distance r from the origin (3/a at the tips).
    """
    if not (a > 0 and math.isfinite(a)):
        raise PathError(f'lemniscate: a must be finite and > 0 [m], got {a}')
    if n < 8:
        raise PathError(f'lemniscate: n must be >= 8, got {n}')
    u = np.linspace(-math.pi / 2, 3 * math.pi / 2, n)
    den = 1.0 + np.sin(u) ** 2
    out = np.column_stack((a * np.cos(u) / den, a * np.sin(u) * np.cos(u) / den))
    out[-1] = out[0]
    return out


def grid_path(corners, resolution: float = 0.05) -> np.ndarray:
    """A grid planner's path ``(n, 2)`` through ``corners`` [m]: what NavFn or Smac 2D give.

    Straight runs between the corners (each run along x, y or a diagonal of the grid),
    sampled every grid cell (``resolution`` [m], Nav2's costmap default 0.05 m) and snapped
    to the cell centres' lattice, so the path turns in place at each corner (a 45 or 90
    degree kink) as an unsmoothed planner output does.
    """
    pts = np.asarray(corners, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[0] < 2 or pts.shape[1] != 2 or not np.isfinite(pts).all():
        raise PathError('grid_path: corners must be two or more finite (x, y) rows [m]')
    if not (resolution > 0 and math.isfinite(resolution)):
        raise PathError(f'grid_path: resolution must be finite and > 0 [m], got {resolution}')
    cells = np.round(pts / resolution).astype(np.int64)
    out = [cells[0]]
    for a, b in zip(cells[:-1], cells[1:]):
        d = b - a
        steps = int(max(abs(d[0]), abs(d[1])))
        if steps == 0:
            continue
        if d[0] != 0 and d[1] != 0 and abs(d[0]) != abs(d[1]):
            raise PathError(f'grid_path: the run {a * resolution} -> {b * resolution} is neither '
                            f'along x, along y nor diagonal on the grid')
        unit = d // steps
        out.extend(a + unit * k for k in range(1, steps + 1))
    return np.asarray(out, dtype=np.float64) * resolution

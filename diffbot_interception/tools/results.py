"""The one result format every tool writes: ``metrics.json``, and its printed table.

``diffbot simulate`` writes it now; ``bringup``, ``report`` and ``reproduce`` write
the same layout, so one reader and one table serve them all.  All quantities are SI.

Layout::

    {"runs": [<run>, ...], <extra top-level keys of the writing tool>}

Each ``<run>`` holds the entry of :func:`diffbot_interception.core.metrics.run_metrics`:

- ``strategy`` (str): ``reference`` | ``line_of_sight`` | ``interception``.
- ``controller`` (str): ``fosmc`` | ``hptc`` | ``kanayama``.
- ``perturbed`` (bool): the perturbation (30) was injected.
- ``J_itse_own`` [s^2 (m^2, rad^2)]: J_ITSE (27) over [0, T] with the strategy's theta_e.
- ``J_itse_pose`` [same]: J_ITSE with theta_e = theta_r - theta (strategies on equal terms).
- ``T_c`` [s]: convergence time (Table 5), earliest t after which max(|x_e|, |y_e|,
  |theta_e|) < eps_c until the perturbation window opens; null if never.
- ``T_c_pose`` [s]: the same with theta_r - theta.
- ``peak_error``: ``{"before"|"during"|"after": {"x_e" [m], "y_e" [m], "theta_e" [rad]}}``,
  peaks of |error| before, during and after the window [t_start, t_end); null if empty.
- ``control_effort``: ``v_peak`` [m/s], ``w_peak`` [rad/s] (peak |command|),
  ``v_integral`` [m], ``w_integral`` [rad] (integral of |command|),
  ``v_total_variation`` [m/s], ``w_total_variation`` [rad/s] (sum of |delta command|,
  the oscillation measure).
- ``energy``: per wheel (R, L) ``tau2_R``, ``tau2_L`` [N^2 m^2 s] (integral of tau^2 dt,
  the copper-loss measure) and ``abs_power_R``, ``abs_power_L`` [J] (integral of
  |tau omega_wheel| dt, the mechanical work), ``total`` [J] (their sum over both wheels),
  ``source``: for ``plant.model: torque`` the dynamic controller's motor torques, for
  ``velocity_lag`` the torques the true robot (8) needs for the lagged velocities (inverse
  dynamics: what the driver's motors must deliver).  Simulations integrate them at every
  plant step; bag reports from /wheel_states (effort, velocity) at the odometry samples;
  null when the bag has no wheel torques.
- ``guard_activations`` (int): control steps where a singularity floor acted.
- ``nonfinite_commands`` (int): control steps whose command was not finite (sent as 0).
- ``samples`` (int), ``duration`` [s]: length of the recorded run.
- ``path_error``: ``{"max", "mean", "rms", "final"}`` [m], the distance from the robot to the
  reference's path (a path's polyline, a built-in curve's trace), beside the error to the
  moving reference above.
- ``goal`` (a path run only): ``reached`` (bool: within ``path.goal_tolerance`` of the held
  end), ``t`` [s] (when; null if not), ``distance`` [m] (last robot position to the path's
  end), ``path_end_time`` [s] (when the reference reaches it).  A path run ends at the goal
  and its ``T_c`` counts until the reference's final stop begins.

Tools add per-run keys, e.g. ``diffbot simulate``: ``source`` ("simulate"), ``label``,
``config`` (path of the parameter file), ``gains`` (``{name: value}`` of the control
law's constants as used), ``T_h`` [s] (interception horizon, null for other
strategies), ``diverged`` (bool).  NaN and infinity are written as ``null``.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from diffbot_interception.core.errors import UsageError

#: (header, unit, width, getter path, format) of each table column
COLUMNS = (
    ('strategy', '', 14, ('strategy',), 's'),
    ('controller', '', 10, ('controller',), 's'),
    ('perturbed', '', 9, ('perturbed',), 'b'),
    ('J_own', '[-]', 9, ('J_itse_own',), '.4f'),
    ('J_pose', '[-]', 9, ('J_itse_pose',), '.4f'),
    ('J_path', '[m2 s2]', 9, ('path', 'J_path'), '.4f'),
    ('d95', '[m]', 6, ('path', 'cross_track', 'p95'), '.3f'),
    ('T_c', '[s]', 6, ('T_c',), '.3f'),
    ('|x_e|w', '[m]', 7, ('peak_error', 'during', 'x_e'), '.3f'),
    ('|y_e|w', '[m]', 7, ('peak_error', 'during', 'y_e'), '.3f'),
    ('|th_e|w', '[rad]', 7, ('peak_error', 'during', 'theta_e'), '.3f'),
    ('|v|max', '[m/s]', 8, ('control_effort', 'v_peak'), '.1f'),
    ('|w|max', '[rad/s]', 8, ('control_effort', 'w_peak'), '.1f'),
    ('TV(v)', '[m/s]', 8, ('control_effort', 'v_total_variation'), '.1f'),
    ('TV(w)', '[rad/s]', 9, ('control_effort', 'w_total_variation'), '.1f'),
    ('guards', '[-]', 6, ('guard_activations',), 'd'),
)

TABLE_NOTE = ('J = J_ITSE (27); J_path: cross-track and progress (core.path_cost), d95 its '
              '95th-percentile cross-track error;\n'
              '|x_e|w, |y_e|w, |th_e|w: peak errors during the perturbation '
              'window;\n'
              'TV: total variation of the command (oscillation); guards: singularity floor '
              'activations; -: none/not available.')


def to_json_value(value: Any) -> Any:
    """``value`` as plain JSON types: numpy scalars and arrays converted, NaN/inf to None."""
    if isinstance(value, Mapping):
        return {str(k): to_json_value(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return to_json_value(value.tolist())
    if isinstance(value, (list, tuple)):
        return [to_json_value(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f'cannot write {type(value).__name__} {value!r} to metrics.json')


def write_metrics(path: str | Path, runs: Iterable[Mapping[str, Any]], **extra: Any) -> Path:
    """Write ``{"runs": [...], **extra}`` to ``path`` as JSON (atomically).

    Parameters
    ----------
    path : str or Path
        Output file; parent directories are created.
    runs : iterable of dict
        One entry per run (see the module docstring for the fields).
    **extra
        Top-level keys of the writing tool (e.g. ``tool``, ``created``, ``config``).

    Returns
    -------
    Path
        The written file.
    """
    if 'runs' in extra:
        raise ValueError("'runs' is reserved for the list of runs")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {'runs': to_json_value(list(runs)), **to_json_value(extra)}
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(json.dumps(doc, indent=2, allow_nan=False) + '\n')
    os.replace(tmp, path)
    return path


def read_metrics(path: str | Path) -> dict:
    """Read a ``metrics.json``; raises UsageError if it is not in the format above."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise UsageError(f'cannot read {path}: {exc.strerror}') from None
    except json.JSONDecodeError as exc:
        raise UsageError(f'{path}: not valid JSON: {exc}') from None
    if not isinstance(doc, dict) or not isinstance(doc.get('runs'), list):
        raise UsageError(f'{path}: not a metrics file (expected an object with a "runs" list)')
    if not all(isinstance(run, dict) for run in doc['runs']):
        raise UsageError(f'{path}: every entry of "runs" must be an object')
    return doc


def _lookup(run: Mapping[str, Any], keys: tuple[str, ...]) -> Any:
    value: Any = run
    for key in keys:
        if not isinstance(value, Mapping):
            return None
        value = value.get(key)
    return value


def _cell(value: Any, fmt: str) -> str:
    if value is None:
        return '-'
    if fmt == 'b':
        return 'yes' if value else 'no'
    if fmt == 's':
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return '-' if math.isnan(value) else ('inf' if value > 0 else '-inf')
    try:
        return format(value, fmt)
    except (TypeError, ValueError):
        return str(value)


def format_table(runs: Iterable[Mapping[str, Any]], note: bool = True) -> str:
    """A fixed-width text table of runs (``metrics.json`` entries), one line per run.

    Missing fields print as ``-``, so entries from any tool (simulation or bag) fit.
    """
    lines = [' '.join(f'{h:>{w}}' if i > 2 else f'{h:<{w}}'
                      for i, (h, _, w, _, _) in enumerate(COLUMNS)),
             ' '.join(f'{u:>{w}}' if i > 2 else f'{u:<{w}}'
                      for i, (_, u, w, _, _) in enumerate(COLUMNS))]
    for run in runs:
        cells = [_cell(_lookup(run, keys), fmt) for _, _, _, keys, fmt in COLUMNS]
        lines.append(' '.join(f'{c:>{w}}' if i > 2 else f'{c:<{w}}'
                              for i, (c, (_, _, w, _, _)) in enumerate(zip(cells, COLUMNS))))
    if note:
        lines.append(TABLE_NOTE)
    return '\n'.join(line.rstrip() for line in lines)

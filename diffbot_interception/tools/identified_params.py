"""The params file of an identified robot: the fitted plant, its control period and limits.

:func:`~diffbot_interception.core.sysid.identification_params` names the values
(``plant.*``, ``sensing.*``, ``scenario.dt_control``, ``limits.*``); :data:`IDENTIFIED_KEYS`
says at which parameter of the spec each is written.  Keys the spec has are set through
the loader's own checks (``Config.replace``); keys it does not have yet (the
``velocity_lag`` plant's, issue 12) are written beside them in the same
``ros__parameters`` tree, unchecked, so the file holds every fitted value; the loader
accepts such a file once the spec has those keys.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from ..core.params import dump_config, flatten
from ..core.spec import SPEC_BY_NAME
from ..core.sysid import Identification, identification_params

#: identification_params' name -> the parameter it is written to.  Point these at the
#: velocity_lag plant's final names when it lands (issue 12); nothing else needs to change.
IDENTIFIED_KEYS = {
    'plant.model': 'plant.model',
    'plant.tau_v': 'plant.tau_v',
    'plant.tau_w': 'plant.tau_w',
    'plant.delay': 'plant.delay',
    'plant.v_max': 'plant.v_max',
    'plant.w_max': 'plant.w_max',
    'plant.a_max': 'plant.a_max',
    'plant.alpha_max': 'plant.alpha_max',
    'scenario.dt_control': 'scenario.dt_control',
    'limits.v_max': 'limits.v_max',
    'limits.w_max': 'limits.w_max',
    'limits.a_max': 'limits.a_max',
    'limits.alpha_max': 'limits.alpha_max',
    'sensing.noise_xy': 'sensing.noise_xy',
    'sensing.noise_theta': 'sensing.noise_theta',
}


@dataclass(frozen=True, eq=False)
class IdentifiedParams:
    """What :func:`identified_params_file` wrote.

    Attributes
    ----------
    path : Path
        The params file.
    cfg : Config
        The base config with every value the spec knows set (validated by the loader).
    pending : dict
        ``{parameter: value}`` written outside the spec (it lacks those keys).
    values : dict
        ``{parameter: value}`` of every identified value, at its target name.
    """

    path: Path
    cfg: Any
    pending: dict
    values: dict


def _insert(tree: dict, flat: Mapping[str, Any]) -> None:
    """Put dotted names into a nested mapping, creating sections as needed."""
    for name, value in flat.items():
        *sections, leaf = name.split('.')
        cursor = tree
        for part in sections:
            cursor = cursor.setdefault(part, {})
        cursor[leaf] = value


def identified_params_file(ident: Identification, base_cfg, path, *, margin: float = 0.9,
                           overrides: Mapping[str, Any] | None = None,
                           header: Sequence[str] = ()) -> IdentifiedParams:
    """Write a ROS params YAML of ``base_cfg`` with the identified robot's values.

    Parameters
    ----------
    ident : Identification
        The fit (:func:`~diffbot_interception.core.sysid.identify`).
    base_cfg : Config
        The scenario, controller and everything else the file keeps.
    path : str or Path
        The file to write (its directory is created).
    margin : float
        ``limits.*`` = margin times the fitted saturation (or the range driven), in (0, 1].
    overrides : mapping, optional
        Further ``{parameter: value}`` of the spec (e.g. ``ros.cmd_vel_stamped``).
    header : sequence of str
        Comment lines written on top.

    Returns
    -------
    IdentifiedParams

    Raises
    ------
    ConfigError
        A value the spec's checks refuse (named).
    """
    fitted = identification_params(ident, margin, base_cfg.scenario.dt_plant)
    values = {IDENTIFIED_KEYS[k]: v for k, v in fitted.items()}
    known = {k: v for k, v in values.items() if k in SPEC_BY_NAME}
    pending = {k: v for k, v in values.items() if k not in SPEC_BY_NAME}
    cfg = base_cfg.replace(**known, **dict(overrides or {}))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    dump_config(cfg, path)
    doc = yaml.safe_load(path.read_text())
    _insert(next(iter(doc.values()))['ros__parameters'], pending)
    comments = ''.join(f'# {line}\n' for line in header)
    path.write_text(comments + yaml.safe_dump(doc, sort_keys=False))
    return IdentifiedParams(path=path, cfg=cfg, pending=pending, values=values)


def read_identified(path) -> dict:
    """``{parameter: value}`` of a params file as YAML holds it (no spec check)."""
    doc = yaml.safe_load(Path(path).read_text())
    return flatten(next(iter(doc.values()))['ros__parameters'])

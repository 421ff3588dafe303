"""The params file of an identified robot: the fitted plant, its rate, limits and a scenario.

:func:`~diffbot_interception.identification.sysid.identification_params` names the values
(``plant.*``, ``sensing.*``, ``scenario.dt_control``, ``limits.*``); every one is a key of
the spec, set through the loader's own checks (``Config.replace``), so the whole file loads
with :func:`~diffbot_interception.core.params.load_config` and ``diffbot tune --config``
tunes on it as it is.

Without a base config of the user's, the file describes a scenario the robot can drive:
:func:`robot_scenario` lays a circle at a fraction of the fitted speed limit, anchored at
the robot's start pose, in realtime mode, on top of the robot profile config/real_robot.yaml.
A base config's own scenario is kept; :func:`reference_peaks` lets identify warn when it
asks for more than the limits allow.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml

from diffbot_interception.core.params import dump_config, flatten
from diffbot_interception.identification.sysid import Identification, identification_params

#: The default scenario identify writes (no --config): a circle at SPEED x limits.v_max whose
#: turn rate stays within TURN x limits.w_max, of radius at least RADIUS [m], RUN [s] long.
SPEED, TURN, RADIUS, RUN = 0.5, 0.5, 0.5, 12.0
#: The bounds identify suggests to ``diffbot tune`` for interception + FOSMC (those of the robot
#: profile's header): a slow robot's gains are small, and behind a lagging driver the horizon
#: T_h matters as much as they do.  On the stand-in of the tests the swarm finds the same
#: optimum from the paper's gains as from the profile's.
TUNE_BOUNDS = ('g1=0:20', 'g2=0:20', 'T_h=0.05:1.5')


@dataclass(frozen=True, eq=False)
class IdentifiedParams:
    """What :func:`identified_params_file` wrote.

    Attributes
    ----------
    path : Path
        The params file.
    cfg : Config
        The config it holds (validated by the loader).
    values : dict
        ``{parameter: value}`` of every identified value.
    """

    path: Path
    cfg: Any
    values: dict


def robot_scenario(v_limit: float, w_limit: float, stamped: bool) -> dict:
    """``{parameter: value}`` of a circle the robot can drive from where it stands.

    Parameters
    ----------
    v_limit : float
        The achieved limit on |v| [m/s] (``limits.v_max`` times ``limits.gain_v``), > 0.
    w_limit : float
        The achieved limit on |omega| [rad/s] (``limits.w_max`` times ``limits.gain_w``), > 0.
    stamped : bool
        Whether the driver takes TwistStamped (``ros.cmd_vel_stamped``).

    Returns
    -------
    dict
        v_d = SPEED v_limit [m/s]; radius max(RADIUS, v_d / (TURN w_limit)) [m]; the circle
        starts at the robot (``scenario.anchor: robot``, reference start (0, 0, 0) moved onto
        the robot's first odometry pose) and turns left; ``ros.mode: realtime``; RUN s.
    """
    v_d = SPEED * v_limit
    radius = max(RADIUS, v_d / (TURN * w_limit))
    return {'scenario.trajectory': 'circle', 'scenario.v_d': v_d, 'scenario.w_d': v_d / radius,
            'scenario.anchor': 'robot', 'scenario.ref_x0': 0.0, 'scenario.ref_y0': 0.0,
            'scenario.ref_theta0': 0.0, 'scenario.x0': 0.0, 'scenario.y0': 0.0,
            'scenario.theta0': 0.0, 'scenario.duration': RUN, 'ros.mode': 'realtime',
            'perturbation.enabled': False, 'ros.cmd_vel_stamped': bool(stamped)}


def reference_peaks(cfg, samples: int = 2001) -> tuple[float, float]:
    """Peak |v_r| [m/s] and |omega_r| [rad/s] of ``cfg``'s reference over its duration."""
    from diffbot_interception.core.reference import build_reference, offline_anchor
    from diffbot_interception.core.trajectories import reference_state
    tp = build_reference(cfg, anchor_pose=offline_anchor(cfg)).tp
    states = np.array([reference_state(tp, t)[3:5]
                       for t in np.linspace(0.0, cfg.scenario.duration, samples)])
    return float(np.abs(states[:, 0]).max()), float(np.abs(states[:, 1]).max())


def identified_params_file(ident: Identification, base_cfg, path, *, margin: float = 0.9,
                           overrides: Mapping[str, Any] | None = None,
                           scenario: bool = False,
                           header: Sequence[str] = ()) -> IdentifiedParams:
    """Write a ROS params YAML of ``base_cfg`` with the identified robot's values.

    Parameters
    ----------
    ident : Identification
        The fit (:func:`~diffbot_interception.identification.sysid.identify`).
    base_cfg : Config
        The controller, gains and everything else the file keeps.
    path : str or Path
        The file to write (its directory is created).
    margin : float
        ``limits.*`` = margin times the fitted saturation (or the range driven), in (0, 1].
    overrides : mapping, optional
        Further ``{parameter: value}`` of the spec (e.g. ``ros.cmd_vel_stamped``).
    scenario : bool
        Replace the base's scenario with :func:`robot_scenario` at the identified limits.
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
    values = identification_params(ident, margin, base_cfg.scenario.dt_plant)
    over = dict(overrides or {})
    if scenario:
        # the reference is what the robot achieves: the command limits times the gains
        # (a skid-steer turning at 0.43 x its command got a circle it could not turn)
        over = {**robot_scenario(values['limits.v_max'] * values['limits.gain_v'],
                                 values['limits.w_max'] * values['limits.gain_w'],
                                 over.get('ros.cmd_vel_stamped', True)), **over}
    cfg = base_cfg.replace(**values, **over)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    dump_config(cfg, path)
    comments = ''.join(f'# {line}\n' for line in header)
    path.write_text(comments + path.read_text())
    return IdentifiedParams(path=path, cfg=cfg, values=values)


def read_identified(path) -> dict:
    """``{parameter: value}`` of a params file as YAML holds it (no spec check)."""
    doc = yaml.safe_load(Path(path).read_text())
    return flatten(next(iter(doc.values()))['ros__parameters'])


def tune_command(path, cfg) -> str:
    """The ``diffbot tune`` command line identify suggests for the params file ``path``."""
    bounds = ''
    if (cfg.strategy.name, cfg.controller.name) == ('interception', 'fosmc'):
        bounds = ' --bounds ' + ' '.join(TUNE_BOUNDS)
    return f'diffbot tune --config {path}{bounds} --out tuned.yaml'


def scenario_text(cfg) -> str:
    """One line on the scenario a params file runs (what the user will see the robot do)."""
    sc = cfg.scenario
    if sc.trajectory == 'circle' and sc.w_d != 0.0:
        shape = f'a circle of radius {abs(sc.v_d / sc.w_d):.3g} m at {sc.v_d:.3g} m/s'
    else:
        shape = f'trajectory {sc.trajectory}'
    where = 'starting at the robot' if sc.anchor == 'robot' else 'fixed in the odom frame'
    return f'{shape}, {where}, {sc.duration:g} s, {cfg.ros.mode}'


def limit_warnings(cfg) -> list[str]:
    """Lines saying where ``cfg``'s reference asks more than its limits allow (none: fine)."""
    v_peak, w_peak = reference_peaks(cfg)
    out = []
    for key, need, bound, unit in (('limits.v_max', v_peak, cfg.limits.v_max, 'm/s'),
                                   ('limits.w_max', w_peak, cfg.limits.w_max, 'rad/s')):
        if math.isfinite(bound) and need > bound:
            out.append(f'the reference needs {need:.3g} {unit}, above {key} {bound:.3g} '
                       f'{unit}: the robot cannot track it; slow the scenario down, or leave '
                       'out --config for a circle at half the limits')
    return out

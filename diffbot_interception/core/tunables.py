"""The one registry of tunable parameters: what PSO tunes and the batch simulator varies.

Each :class:`Tunable` names one quantity of the closed loop (``g1``, ``T_h``, ``k_v``...)
and says where it lives: its slot in a packed vector of the simulator (``cp`` of
:mod:`.controllers`, ``sp`` of :mod:`.transform`, ``dp`` of :mod:`.dynamics`, ``fp`` of a
path follower, core.followers), the
config key it is read from for each controller (a strategy-dependent key is written with
``{strategy}``), which strategies it acts on, and its default PSO bounds per controller.
The tuning tools, the simulator's column overrides, the "gains" of metrics.json and the
range checks are all derived from :data:`TUNABLES`; adding a tunable is one entry here.

Order matters: it is the order of the default bounds (the PSO dimensions) and of the
reported gains.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping, Optional

from diffbot_interception.core import controllers as ctl
from diffbot_interception.core import dynamics as dyn
from diffbot_interception.core import steady_error as se
from diffbot_interception.core import transform as tf
from diffbot_interception.core.followers.mppi_params import TABLE as _MPPI_TABLE
from diffbot_interception.core.followers.param_table import slots as _slots
from diffbot_interception.core.followers.tables import GRACEFUL_TABLE, RPP_TABLE
from diffbot_interception.core.spec import CONTROLLERS, SPEC_BY_NAME, STRATEGIES, TRACKING_LAWS, ParamSpec


def _keys(key: str, controllers=TRACKING_LAWS) -> Mapping[str, str]:
    return {c: key for c in controllers}


@dataclass(frozen=True)
class Tunable:
    """One tunable quantity (see the module docstring)."""

    name: str
    vector: str
    slot: int
    keys: Mapping[str, str]
    index: Optional[int] = None
    strategies: Optional[tuple] = None
    bounds: Mapping[str, tuple] = field(default_factory=dict)
    gain: bool = True

    def acts_on(self, strategy: str, controller: str) -> bool:
        """True when the combination's closed loop depends on this quantity."""
        return controller in self.keys and (self.strategies is None or strategy in self.strategies)

    def config_key(self, strategy: str, controller: str) -> str:
        """The dotted config key holding it for the combination (KeyError if none)."""
        return self.keys[controller].format(strategy=strategy)

    def spec(self, strategy: str, controller: str) -> ParamSpec:
        """The parameter table entry whose range bounds it for the combination."""
        return SPEC_BY_NAME[self.config_key(strategy, controller)]


def _follower(follower: str, table, name: str, lo: float, hi: float) -> Tunable:
    """A follower's parameter (Nav2's name, slot of its table in ``fp``), tuned in [lo, hi]."""
    return Tunable(name, 'fp', _slots(table)[name], {follower: f'{follower}.{name}'},
                   bounds={follower: (lo, hi)})


def _follower_tunables() -> tuple:
    """The followers' main parameters.  Default bounds from Nav2's meanings: speeds 0.1-5 m/s
    (Nav2's 0.5 m/s default to the paper's 4 m/s reference); RPP's lookahead 0.1-3 m and
    curvature-scaling radius 0.1-5 m (defaults 0.6 m, 0.9 m); Graceful's gains 0.1-10 around
    Park and Kuipers' k_phi = 2, k_delta = 1, beta 0-2 and lambda 0.5-4 (defaults 0.4, 2);
    MPPI's temperature 0.01-2 (0.3), gamma 0-0.1 (0.015), sampling stds 0.05-1 m/s and
    0.05-2 rad/s (0.2, 0.4) and its three critics' weights 0-20 (5, 2.2, 5)."""
    r, g, m = RPP_TABLE, GRACEFUL_TABLE, _MPPI_TABLE
    return (_follower('rpp', r, 'desired_linear_vel', 0.1, 5.0),
            _follower('rpp', r, 'lookahead_dist', 0.1, 3.0),
            _follower('rpp', r, 'regulated_linear_scaling_min_radius', 0.1, 5.0),
            _follower('graceful', g, 'k_phi', 0.1, 10.0),
            _follower('graceful', g, 'k_delta', 0.1, 10.0),
            _follower('graceful', g, 'beta', 0.0, 2.0),
            _follower('graceful', g, 'lambda', 0.5, 4.0),
            _follower('graceful', g, 'v_linear_max', 0.1, 5.0),
            _follower('mppi', m, 'temperature', 0.01, 2.0),
            _follower('mppi', m, 'gamma', 0.0, 0.1),
            _follower('mppi', m, 'vx_std', 0.05, 1.0),
            _follower('mppi', m, 'wz_std', 0.05, 2.0),
            _follower('mppi', m, 'vx_max', 0.1, 5.0),
            _follower('mppi', m, 'PathFollowCritic.cost_weight', 0.0, 20.0),
            _follower('mppi', m, 'PathAngleCritic.cost_weight', 0.0, 20.0),
            _follower('mppi', m, 'GoalCritic.cost_weight', 0.0, 20.0))


_G = {'fosmc': 'fosmc.gains.{strategy}', 'hptc': 'hptc.gains'}
_GAIN_BOUNDS = {'fosmc': (0.0, 100.0), 'hptc': (0.0, 100.0)}  # all of Tables 3-4 lies inside
_FOSMC_HPTC = ('fosmc', 'hptc')

#: Every tunable. Default bounds: gains in [0, 100] hold all of the paper's Tables 3-4;
#: gamma in [0.001, 10] and t_p in [0.001, 2] s hold Table 4's 0.01, 0.01 and 0.001 s.
TUNABLES: tuple[Tunable, ...] = (
    Tunable('gamma1', 'cp', ctl.GAMMA1, _keys('hptc.gamma1', ('hptc',)), bounds={'hptc': (0.001, 10.0)}),
    Tunable('gamma2', 'cp', ctl.GAMMA2, _keys('hptc.gamma2', ('hptc',)), bounds={'hptc': (0.001, 10.0)}),
    Tunable('t_p', 'cp', ctl.T_P, _keys('hptc.t_p', ('hptc',)), bounds={'hptc': (0.001, 2.0)}),
    Tunable('g1', 'cp', ctl.G1, _G, index=0, bounds=_GAIN_BOUNDS),
    Tunable('g2', 'cp', ctl.G2, _G, index=1, bounds=_GAIN_BOUNDS),
    Tunable('phi', 'cp', ctl.PHI, {'fosmc': 'fosmc.phi', 'hptc': 'hptc.phi'}),
    Tunable('lambda1', 'cp', ctl.L1, _keys('fosmc.lambda1', _FOSMC_HPTC)),
    Tunable('lambda2', 'cp', ctl.L2, _keys('fosmc.lambda2', _FOSMC_HPTC)),
    Tunable('lambda3', 'cp', ctl.L3, _keys('fosmc.lambda3', _FOSMC_HPTC)),
    Tunable('k_x', 'cp', ctl.K_X, _keys('kanayama.k_x', ('kanayama',)), bounds={'kanayama': (0.0, 50.0)}),
    Tunable('k_y', 'cp', ctl.K_Y, _keys('kanayama.k_y', ('kanayama',)), bounds={'kanayama': (0.0, 50.0)}),
    Tunable('k_theta', 'cp', ctl.K_TH, _keys('kanayama.k_theta', ('kanayama',)),
            bounds={'kanayama': (0.0, 50.0)}),
    Tunable('T_h', 'sp', tf.T_H, _keys('strategy.horizon'), strategies=('interception',), gain=False),
    Tunable('ki_v', 'cp', se.KI_V, _keys('controller.ki_v')),  # the steady-error term's
    Tunable('ki_w', 'cp', se.KI_W, _keys('controller.ki_w')),  # integral gains (issue 22)
    Tunable('k_v', 'dp', dyn.K_V, _keys('dynamics.k_v'), gain=False),
    Tunable('k_w', 'dp', dyn.K_W, _keys('dynamics.k_w'), gain=False),
) + _follower_tunables()

BY_NAME: Mapping[str, Tunable] = MappingProxyType({t.name: t for t in TUNABLES})
NAMES: tuple[str, ...] = tuple(BY_NAME)
assert all(set(t.keys) <= set(CONTROLLERS) and set(t.bounds) <= set(t.keys) for t in TUNABLES)
assert all(t.strategies is None or set(t.strategies) <= set(STRATEGIES) for t in TUNABLES)


def tunable(name: str) -> Tunable:
    """The registry entry of ``name``; ValueError naming the allowed names otherwise."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise ValueError(f'unknown tunable parameter {name!r}; allowed: {", ".join(NAMES)}') from None


def used_names(strategy: str, controller: str) -> tuple[str, ...]:
    """Names of the tunables that act on the combination, in registry order."""
    return tuple(t.name for t in TUNABLES if t.acts_on(strategy, controller))


def default_bounds(controller: str) -> dict[str, tuple]:
    """``{name: (lo, hi)}`` tuned by default for ``controller`` (``diffbot tune`` without
    --bounds, ``diffbot reproduce``), in registry order."""
    return {t.name: t.bounds[controller] for t in TUNABLES if controller in t.bounds}


#: the followers' speed bounds [m/s], held to what the robot can do by :func:`robot_bounds`
SPEEDS = frozenset({'desired_linear_vel', 'v_linear_max', 'vx_max'})


def robot_bounds(bounds: Mapping[str, tuple], v_max: float, v_finish: float) -> dict[str, tuple]:
    """``bounds`` with each speed of :data:`SPEEDS` held to [max(lo, v_finish), v_max] for a
    robot of top speed ``v_max`` [m/s] (``limits.v_max``) on a path it must finish at an
    average of at least ``v_finish`` [m/s] (its length over the scenario's duration): a
    speed above v_max is the same command as v_max once limited (a flat cost, whose optimum
    sits anywhere on it), and one below v_finish cannot reach the end in time.  ValueError
    if v_finish > v_max (the path cannot be driven in time)."""
    if not v_finish <= v_max:
        raise ValueError(f'the path needs {v_finish:.3g} m/s on average to finish in time, above '
                         f'limits.v_max = {v_max:.3g} m/s: lengthen scenario.duration')
    out = {}
    for name, (lo, hi) in bounds.items():
        if name in SPEEDS:
            hi = min(hi, v_max)
            lo = min(max(lo, v_finish), hi)
        out[name] = (lo, hi)
    return out


def gain_names(controller: str) -> tuple[str, ...]:
    """The control law's own constants, reported as its "gains" in metrics.json."""
    return tuple(t.name for t in TUNABLES if t.gain and controller in t.keys)

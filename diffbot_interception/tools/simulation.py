"""One combination simulated offline: its metrics.json entry and its plotted series.

Shared by ``diffbot simulate``, ``tune`` (the tuned run's report) and ``reproduce``.
"""
from __future__ import annotations

import math

from diffbot_interception.core.combos import PAPER_COMBOS, combo_label
from diffbot_interception.core.spec import FOLLOWERS


def combinations(cfg, strategy=None, controller=None) -> list[tuple[str, str]]:
    """The (strategy, controller) pairs to run: the paper's four, or the one asked for.

    A path follower runs with strategy ``reference`` whatever is asked: no strategy applies
    to it, and its J_ITSE is measured with theta_e = theta_r - theta (J_own = J_pose).
    """
    if strategy is None and controller is None:
        return list(PAPER_COMBOS)
    controller = controller or cfg.controller.name
    return [('reference' if controller in FOLLOWERS else strategy or cfg.strategy.name, controller)]


def path_overrides(path_file) -> dict:
    """The overrides of a ``--path FILE`` option: follow that file's waypoints (none if None)."""
    return {} if path_file is None else {'scenario.trajectory': 'path', 'path.file': str(path_file)}


def gains_used(res, controller: str, i: int = 0) -> dict:
    """``{name: value}`` of the control law's constants exactly as run ``i`` used them."""
    from diffbot_interception.core.tunables import gain_names
    return {name: res.value(name, i) for name in gain_names(controller)}


def simulate_combo(cfg, strategy, controller, config_path):
    """Simulate one combination; returns (metrics entry, RunSeries).

    A path's run ends where the ROS graph's plant ends it: at the first step with the
    reference holding its end and the robot within ``path.goal_tolerance`` of it.
    """
    from diffbot_interception.core.metrics import final_stop_time, run_metrics, wheel_energy
    from diffbot_interception.core.paths.timed import path_error
    from diffbot_interception.core.reference import build_reference, offline_anchor, reference_polyline
    from diffbot_interception.core.simulate import simulate
    from diffbot_interception.core.trajectories import goal_step, reference_end
    from diffbot_interception.plots import RunSeries, series_from_sim
    cfg = cfg.replace(**{'strategy.name': strategy, 'controller.name': controller})
    res = simulate(cfg)
    ref = build_reference(cfg, anchor_pose=offline_anchor(cfg))
    n = int(res.n_valid[0])
    end = reference_end(ref.tp)
    goal = goal_step(end, res.t[:n], res.state[0, :n, :2], cfg.path.goal_tolerance)
    n = n if goal is None else goal + 1
    polyline = reference_polyline(ref, res.t)
    distance = path_error(polyline, res.state[0, :n, :2])
    entry = run_metrics(res.t[:n], res.err[0, :n], res.theta_e_pose[0, :n], res.cmd[0, :n],
                        cfg, res.guard_activations[0], res.nonfinite[0],
                        wheel_energy(*res.energy[0, :n].sum(axis=0), cfg.plant.model),
                        path_distance=distance,
                        stop_time=math.inf if end is None else final_stop_time(res.t[:n], res.reference(0)[:n, 3]))
    entry.update(source='simulate', label=f'{strategy}+{controller}', config=str(config_path),
                 gains=gains_used(res, controller), diverged=bool(res.diverged[0]),
                 T_h=cfg.strategy.horizon if strategy == 'interception' and controller not in FOLLOWERS
                 else None, path=path_measures(cfg, res, n))
    if end is not None:
        entry['goal'] = goal_entry(end, res.t[n - 1], res.state[0, n - 1, :2], goal is not None)
    series = series_from_sim(res, 0, combo_label(strategy, controller))
    series = RunSeries(series.label, series.t[:n], series.pose[:n], series.ref[:n],
                       series.err[:n], series.cmd[:n], series.torque[:n],
                       path=polyline if ref.timed is not None else None)
    return entry, series


def path_measures(cfg, res, n: int, i: int = 0) -> dict:
    """metrics.json ``path`` (core.path_cost.path_entry) of run ``i``'s first ``n`` samples.

    The end counts as reached within core.metrics.end_tolerance (``path.goal_tolerance``,
    or for a follower at least its own goal checker's ``xy_goal_tolerance``: it stops
    there); the saturation time is the loop's count of steps a limit acted (full measures).
    """
    from diffbot_interception.core.metrics import S_SAT, end_tolerance
    from diffbot_interception.core.path_cost import path_entry
    sat = float(res.stats[i, S_SAT]) * res.dtc_ns * 1e-9 if res.measures == 'all' else None
    return path_entry(res.t[:n], res.state[i, :n, :2], res.ref[:n, :2], res.path, res.path_s,
                      cfg.metrics.progress_weight, end_tolerance(cfg), sat)


def goal_entry(end, t_last, xy_last, reached: bool) -> dict:
    """metrics.json ``goal`` of a path run: reached, when [s], end distance [m]."""
    return {'reached': bool(reached), 't': float(t_last) if reached else None,
            'distance': math.hypot(xy_last[0] - end[1], xy_last[1] - end[2]),
            'path_end_time': float(end[0])}

"""One combination simulated offline: its metrics.json entry and its plotted series.

Shared by ``diffbot simulate``, ``tune`` (the tuned run's report) and ``reproduce``.
"""
from __future__ import annotations

from .combos import PAPER_COMBOS, combo_label


def combinations(cfg, strategy=None, controller=None) -> list[tuple[str, str]]:
    """The (strategy, controller) pairs to run: the paper's four, or the one asked for."""
    if strategy is None and controller is None:
        return list(PAPER_COMBOS)
    return [(strategy or cfg.strategy.name, controller or cfg.controller.name)]


def gains_used(res, controller: str, i: int = 0) -> dict:
    """``{name: value}`` of the control law's constants exactly as run ``i`` used them."""
    from ..core.tunables import gain_names
    return {name: res.value(name, i) for name in gain_names(controller)}


def simulate_combo(cfg, strategy, controller, config_path):
    """Simulate one combination; returns (metrics entry, RunSeries)."""
    from ..core.metrics import run_metrics, wheel_energy
    from ..core.simulate import simulate
    from ..plots import RunSeries, series_from_sim
    cfg = cfg.replace(**{'strategy.name': strategy, 'controller.name': controller})
    res = simulate(cfg)
    n = int(res.n_valid[0])
    entry = run_metrics(res.t[:n], res.err[0, :n], res.theta_e_pose[0, :n], res.cmd[0, :n],
                        cfg, res.guard_activations[0], res.nonfinite[0],
                        wheel_energy(*res.energy[0, :n].sum(axis=0), cfg.plant.model))
    entry.update(source='simulate', label=f'{strategy}+{controller}', config=str(config_path),
                 gains=gains_used(res, controller), diverged=bool(res.diverged[0]),
                 T_h=cfg.strategy.horizon if strategy == 'interception' else None)
    series = series_from_sim(res, 0, combo_label(strategy, controller))
    if n < res.t.size:
        series = RunSeries(series.label, series.t[:n], series.pose[:n], series.ref[:n],
                           series.err[:n], series.cmd[:n], series.torque[:n])
    return entry, series

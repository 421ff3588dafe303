"""Does a lagging robot need a horizon above the tune's default bound T_h <= 1.5 s? (issue 22 item 5)

For each params file (an identified robot on its circle, e.g. the stand-ins' ``circle.yaml`` of
test/graph/test_identify_bases_graph.py kept with ``pytest --basetemp DIR``), tunes g1, g2 and
T_h on the identified model with the upper bound of T_h at each of ``--upper`` (cost J_ITSE own,
as identify's printed tune line), then prints for each tuned set:

- the tuned values and the three costs (J_own depends on T_h itself: theta_e is measured
  towards the point T_h ahead, so J_pose and J_path are the fair comparison across bounds);
- the closed loop on the model: the path error (largest over the last half, mean) on the circle;
- the same gains on a planner's path with corners (``--path``, at the circle's speed): largest
  and mean path error over the whole run (a long horizon aims across the corners);

then, with the gains of the first bound held, J_pose and the circle's path error over a sweep of
T_h alone (the shape of the cost beyond the bound).

    PYTHONPATH=. .venv/bin/python benchmarks/bench_horizon_bound.py DIR/.../circle.yaml [...]
"""
import argparse
import os
import pathlib

import numpy as np
from bench_skid_model import simulated_error

from diffbot_interception.core.params import load_config
from diffbot_interception.core.paths.timed import path_error
from diffbot_interception.core.simulate import cost, simulate
from diffbot_interception.tools import tuning

REPO = pathlib.Path(__file__).resolve().parents[1]
NAMES = ('g1', 'g2', 'T_h')


def circle_error(cfg):
    """(largest, mean) path error [m] over the last half of cfg's simulated run (true pose),
    the window bench_skid_model and the bases' graph test use."""
    e = simulated_error(cfg)
    return e.max(), e.mean()


def corner_error(cfg, path_file):
    """(largest, mean) path error [m] over the whole run on ``path_file`` at cfg's v_d."""
    c = cfg.replace(**{'scenario.trajectory': 'path', 'path.file': str(path_file),
                       'scenario.duration': 60.0})
    r = simulate(c)
    n = int(r.n_valid[0])
    e = path_error(r.reference(0)[:, :2], r.state[0, :n, :2])
    return e.max(), e.mean()


def costs(cfg, x):
    return [float(cost(cfg, NAMES, np.asarray(x)[None, :], v)[0]) for v in ('own', 'pose', 'path')]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('configs', nargs='+', type=pathlib.Path)
    p.add_argument('--upper', nargs='+', type=float, default=[1.5, 2.5, 4.0],
                   help='upper bounds of T_h to tune with [s] (default: %(default)s)')
    p.add_argument('--path', type=pathlib.Path, default=REPO / 'config/paths/planner_corners.csv',
                   help='path with corners (default: config/paths/planner_corners.csv)')
    p.add_argument('--sweep', nargs='+', type=float, default=[0.5, 1.0, 1.5, 2.0, 3.0, 4.0])
    a = p.parse_args()
    print(f'load average {os.getloadavg()[0]:.2f}')
    for path in a.configs:
        cfg = load_config(path)
        sc = cfg.scenario
        print(f'\n{path}: plant {cfg.plant.model}, circle {sc.v_d:.3g} m/s radius '
              f'{abs(sc.v_d / sc.w_d):.3g} m, {sc.duration:g} s')
        print(f'{"T_h <=":>7} {"g1":>7} {"g2":>7} {"T_h":>6} {"J_own":>9} {"J_pose":>9} '
              f'{"J_path":>9} {"circle max/mean [mm]":>21} {"corners max/mean [mm]":>22}')
        held = None
        for upper in a.upper:
            bounds = tuning.parse_bounds(['g1=0:20', 'g2=0:20', f'T_h=0.05:{upper:g}'],
                                         cfg.strategy.name, cfg.controller.name)
            out = tuning.run_tune(cfg, bounds, variant='own', seed=0)
            held = out.x if held is None else held
            j = costs(cfg, out.x)
            cm, cmean = circle_error(out.cfg)
            km, kmean = corner_error(out.cfg, a.path)
            print(f'{upper:7.2f} {out.x[0]:7.3f} {out.x[1]:7.3f} {out.x[2]:6.2f} {j[0]:9.3g} '
                  f'{j[1]:9.3g} {j[2]:9.3g} {1e3 * cm:10.2f} / {1e3 * cmean:<8.2f} '
                  f'{1e3 * km:10.1f} / {1e3 * kmean:<8.1f}')
        print(f'T_h alone, g1 {held[0]:.3f}, g2 {held[1]:.3f} held:')
        for th in a.sweep:
            x = np.array([held[0], held[1], th])
            c = tuning.apply_values(cfg, NAMES, x)
            j = costs(cfg, x)
            cm, cmean = circle_error(c)
            km, kmean = corner_error(c, a.path)
            print(f'  T_h {th:4.2f}: J_pose {j[1]:.3g}, J_path {j[2]:.3g}; circle {1e3 * cm:.2f} / '
                  f'{1e3 * cmean:.2f} mm; corners {1e3 * km:.1f} / {1e3 * kmean:.1f} mm')


if __name__ == '__main__':
    main()

"""Benchmark of the path core (issue 11): timing a path, evaluating it, measuring path error.

Targets on the 2-core reference machine: a path of 100,000 poses (a 60 m arc) timed at
dt = 1 ms in at most 3 s; the issue's shapes (a 400-pose rounded rectangle, a lemniscate) in
at most 0.5 s each; path_error of 10,000 robot positions against a 10,000-point polyline in at
most 5 s.  Also reported: path_state per call from Python (the reference node's use) and
inside a compiled loop (the batch simulator's), and the fine-grid size.

    python benchmarks/bench_path.py          # prints the table
"""
from __future__ import annotations

import time

import numba
import numpy as np

from diffbot_interception.core.paths.curve import PathCurve
from diffbot_interception.core.paths.timed import (
    build_timed_path,
    lemniscate,
    pack_path,
    path_error,
    path_state,
    rounded_rectangle,
)

BIG_TARGET = 3.0      # [s]
SHAPE_TARGET = 0.5    # [s]
ERROR_TARGET = 5.0    # [s]


def entry(name, value, unit, target=None) -> dict:
    """One benchmark figure; ``target`` is an upper bound, ``meets`` None without one."""
    meets = None if target is None else bool(value <= target)
    return {'name': name, 'value': float(value), 'unit': unit, 'target': target, 'meets': meets}


def _best_of(fn, repeat=3) -> float:
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


@numba.njit(cache=False)
def _sweep(pv, ts):
    acc = 0.0
    for i in range(ts.shape[0]):
        acc += path_state(pv, ts[i])[0]
    return acc


def bench_build() -> list:
    a = np.linspace(0.0, 6.0, 100_000)
    big = np.column_stack((10 * np.cos(a), 10 * np.sin(a)))
    build_timed_path(big[:10], 1.0, dt=0.001)  # imports, numba dispatch of path_state warm
    rows = [entry('path.build.poses_100000_dt_1ms', _best_of(
        lambda: build_timed_path(big, 1.0, dt=0.001)), 's', BIG_TARGET)]
    for name, pts in (('rounded_rectangle_400', rounded_rectangle(4.0, 3.0, 0.5, 400)),
                      ('lemniscate_400', lemniscate(2.0, 400))):
        rows.append(entry(f'path.build.{name}_dt_1ms',
                          _best_of(lambda: build_timed_path(pts, 1.0, dt=0.001)), 's', SHAPE_TARGET))  # noqa: B023 (called within this iteration)
        rows.append(entry(f'path.grid_points.{name}', PathCurve(pts, 1.0, 1.0, 2.0).u.shape[0], '-'))
    return rows


def bench_state() -> list:
    tp = build_timed_path(lemniscate(2.0, 400), 1.0, dt=0.001)
    pv = pack_path(tp)
    ts = np.linspace(-1.0, tp.t_end + 1.0, 200_000)
    _sweep(pv, ts[:10])
    compiled = _best_of(lambda: _sweep(pv, ts)) / ts.shape[0]
    few = ts[::100]
    python = _best_of(lambda: [path_state(pv, t) for t in few]) / few.shape[0]
    return [entry('path.state.python_call', python * 1e6, 'us'),
            entry('path.state.compiled_call', compiled * 1e9, 'ns')]


def bench_error() -> list:
    rng = np.random.default_rng(0)
    poly = np.cumsum(rng.normal(size=(10_000, 2)), axis=0)
    robots = rng.uniform(poly.min(0), poly.max(0), (10_000, 2))
    return [entry('path.error.10000_x_10000',
                  _best_of(lambda: path_error(poly, robots), repeat=1), 's', ERROR_TARGET)]


def bench_message() -> list:
    """What the reference node does with a planner's 100,000-pose nav_msgs/Path: poses to
    waypoints, the reference built (core.reference, dt 1 ms), its /reference_plan written and
    read back, and the /reference_path poses sampled."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    from std_msgs.msg import Float64MultiArray

    from diffbot_interception.core.params import load_config
    from diffbot_interception.core.reference import build_reference, path_samples
    from diffbot_interception.wire.messages import fill_plan, path_points, plan_of
    a = np.linspace(0.0, 6.0, 100_000)
    msg = Path()
    for x, y in zip(10 * np.cos(a), 10 * np.sin(a)):
        pose = PoseStamped()
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        msg.poses.append(pose)
    cfg = load_config(None, {'scenario.trajectory': 'path', 'scenario.v_d': 1.0})
    points = path_points(msg)
    ref = build_reference(cfg, points)
    plan = Float64MultiArray()
    return [entry('node.path_message_to_points.poses_100000', _best_of(lambda: path_points(msg)), 's'),
            entry('node.build_reference.poses_100000', _best_of(lambda: build_reference(cfg, points)), 's'),
            entry('node.reference_plan.doubles', ref.tp.shape[0] + 2, '-'),
            entry('node.reference_plan.write_read', _best_of(
                lambda: plan_of(fill_plan(plan, ref.tp, 0) or plan)), 's'),
            entry('node.reference_path.sample', _best_of(lambda: path_samples(ref, 10.0)), 's')]


def run() -> list:
    """All rows ``{"name", "value", "unit", "target", "meets"}``."""
    return bench_build() + bench_state() + bench_error() + bench_message()


if __name__ == '__main__':
    from run_all import format_table  # the one table of every benchmark
    print(format_table(run()))

"""A study's path columns (issue 24 item 2): every controller's row carries J_path, the path
error's mean / p95 / max, the progress deficit, the time to goal and the saturation time from
the in-loop stats, and they equal what numpy computes from a recorded ``simulate()`` of the
same row (the path's foot points found here by a global nearest-segment search, not the
loop's forward search)."""
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from diffbot_interception.core.metrics import S_SAT, end_tolerance
from diffbot_interception.core.simulate import simulate
from diffbot_interception.studies.design import load_spec
from diffbot_interception.studies.run import PATH_MEASURES, row_values, run_chunk

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def _write_paths(folder):
    """Two open paths that never come back near themselves: an arc and an S."""
    (folder / 'paths').mkdir()
    a = np.linspace(0.0, 0.5 * math.pi, 40)
    arc = np.column_stack([1.5 * np.sin(a), 1.5 * (1.0 - np.cos(a))])
    x = np.linspace(0.0, 2.5, 50)
    s_curve = np.column_stack([x, 0.4 * np.sin(x * 2.0 * math.pi / 2.5)])
    for name, pts in (('arc', arc), ('s', s_curve)):
        lines = ['x,y'] + [f'{p[0]:.6f},{p[1]:.6f}' for p in pts]
        (folder / 'paths' / f'{name}.csv').write_text('\n'.join(lines) + '\n')


def _spec(tmp_path, extra_set=None):
    _write_paths(tmp_path)
    doc = {'base': str(CONFIG / 'benchmark_robot.yaml'), 'samples': 2, 'seed': 4,
           'combos': [{'strategy': 'interception', 'controller': 'fosmc'}, {'controller': 'rpp'}],
           'vary': {'path.file': {'grid': ['paths/arc.csv', 'paths/s.csv']},
                    'sensing.seed': {'choice': [1, 2, 3]}},
           'set': {'scenario.duration': 14.0, **(extra_set or {})}}
    path = tmp_path / 'spec.yaml'
    path.write_text(yaml.safe_dump(doc))
    return load_spec(path)


def _nearest(path, s, xy):
    """d (n,) and arc length (n,) of the nearest point of the polyline ``path`` to each xy."""
    a, b = path[:-1, None, :2], path[1:, None, :2]
    ab = b - a
    p = xy[None, :, :]
    f = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0.0, 1.0)
    foot = a + f[..., None] * ab
    dist = np.linalg.norm(p - foot, axis=-1)  # (segments, n)
    j = dist.argmin(axis=0)
    cols = np.arange(xy.shape[0])
    return dist[j, cols], s[j] + f[j, cols] * (s[j + 1] - s[j])


def _expected(cfg):
    """The path columns of one run, from its recorded arrays with numpy."""
    res = simulate(cfg)
    n = int(res.n_valid[0])
    t, xy = res.t[:n], res.state[0, :n, :2]
    d, sr = _nearest(res.path, res.path_s, xy)
    s_end = res.path_s[-1]
    deficit = s_end - sr[-1]
    at_end = np.flatnonzero(s_end - sr <= end_tolerance(cfg))
    s_ref = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(res.ref[:n, :2], axis=0).T))))
    lag = np.maximum(np.minimum(s_ref, s_end - end_tolerance(cfg)) - sr, 0.0)
    return {'J_path': float(np.sum(t[:-1] * (d[:-1] ** 2 + cfg.metrics.progress_weight * lag[:-1] ** 2)
                                   * np.diff(t))),
            'path_error_mean': float(d.mean()), 'path_error_p95': float(np.percentile(d, 95)),
            'path_error_max': float(d.max()), 'progress_deficit': float(deficit),
            'time_to_goal': float(t[at_end[0]]) if at_end.size else math.nan,
            'saturation_time': float(res.stats[0, S_SAT]) * res.dtc_ns * 1e-9}


def test_path_columns_equal_a_recorded_run_of_the_same_row(tmp_path):
    spec = _spec(tmp_path)
    out = run_chunk(spec, 0, spec.n_rows)
    assert {r['combo'] for r in out['rows']} == {'interception+fosmc', 'rpp'}
    for row in out['rows']:
        combo, values = row_values(spec, row['row'])
        want = _expected(combo.config.update(values))
        assert set(PATH_MEASURES) <= set(row)
        for key in ('J_path', 'path_error_mean', 'path_error_max', 'progress_deficit'):
            assert row[key] == pytest.approx(want[key], rel=1e-9, abs=1e-12), (row['combo'], key)
        # the loop's p95 is a 1 mm histogram's: within half a bin and a sample's gap
        assert abs(row['path_error_p95'] - want['path_error_p95']) <= 1.5e-3, row['combo']
        assert row['time_to_goal'] == pytest.approx(want['time_to_goal'], abs=1e-12, nan_ok=True)
        assert row['saturation_time'] == pytest.approx(want['saturation_time'], abs=1e-12)
        assert math.isfinite(row['time_to_goal']), row  # both reach the end of these paths
        assert 0.0 < row['path_error_mean'] < row['path_error_p95'] <= row['path_error_max'] + 1e-3


def test_a_tight_turn_rate_limit_saturates_a_tracking_law_most_of_the_time(tmp_path):
    spec = _spec(tmp_path, {'limits.w_max': 0.02})
    rows = run_chunk(spec, 0, spec.n_rows)['rows']
    fosmc = [r for r in rows if r['combo'] == 'interception+fosmc']
    assert fosmc and all(r['saturation_time'] > 0.5 * 14.0 for r in fosmc)


@pytest.mark.parametrize('follower', ['rpp', 'graceful'])
def test_a_follower_on_a_closed_path_is_not_at_its_goal_where_it_starts(follower):
    """The circle ends where it starts: the goal counts as near only along the path too
    (core.followers.path_follow), so the follower drives the lap instead of stopping."""
    from diffbot_interception.core.params import load_config
    cfg = load_config(CONFIG / 'benchmark_robot.yaml',
                      {'path.file': str(CONFIG / 'paths' / 'circle.csv'), 'controller.name': follower,
                       'scenario.duration': 6.0})
    res = simulate(cfg)
    assert np.abs(res.cmd[0, :, 0]).max() > 0.2
    assert np.hypot(*res.state[0, -1, :2]) > 1.0  # a sixth of the lap (1 m radius) on

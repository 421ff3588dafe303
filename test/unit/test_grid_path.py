"""grid_path: a grid planner's unsmoothed path, and the shipped benchmark paths (issue 24)."""
import math
from pathlib import Path

import numpy as np
import pytest

from diffbot_interception.core.paths.waypoints import PathError, grid_path, read_waypoints, rounded_rectangle

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'paths'


def test_runs_are_cell_by_cell_and_turn_at_the_corners():
    g = grid_path([(0, 0), (0.2, 0), (0.2, 0.1), (0.3, 0.2)], 0.05)
    # hand count: 4 cells along x, 2 along y, 2 diagonal, plus the start
    assert g.shape == (9, 2)
    steps = np.diff(g, axis=0)
    assert np.allclose(np.hypot(*steps.T)[:6], 0.05) and np.allclose(np.hypot(*steps.T)[6:], 0.05 * math.sqrt(2))
    assert np.allclose(g[4], (0.2, 0)) and np.allclose(g[6], (0.2, 0.1)) and np.allclose(g[-1], (0.3, 0.2))


def test_a_run_off_the_grid_directions_is_refused():
    with pytest.raises(PathError, match='neither'):
        grid_path([(0, 0), (0.2, 0.1)], 0.05)
    with pytest.raises(PathError, match='resolution'):
        grid_path([(0, 0), (1, 0)], 0.0)


def test_the_shipped_benchmark_paths_are_what_their_headers_say():
    corners = read_waypoints(CONFIG / 'planner_corners.csv')
    assert np.allclose(corners, grid_path([(0, 0), (2, 0), (2, 1.5), (0.5, 1.5), (0.5, 2.5), (1.5, 3.5)]))
    rect = read_waypoints(CONFIG / 'rounded_rectangle.csv')
    assert np.allclose(rect, rounded_rectangle(3.0, 2.0, 0.4, 200), atol=1e-6)

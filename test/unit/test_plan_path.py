"""The follower's path from a plan (core/followers/plan_path.py) and the node's Follower
wrapper (core/followers/follower.py), against geometry written out here."""
import math

import numpy as np
import pytest

from diffbot_interception.core.followers.follower import Follower
from diffbot_interception.core.followers.from_config import follower_params
from diffbot_interception.core.followers.path_follow import GOAL_REACHED
from diffbot_interception.core.followers.plan_path import PATH_SPACING, plan_path, plan_span, same_plan
from diffbot_interception.core.params import load_config
from diffbot_interception.core.reference import build_reference

CIRCLE = {'scenario.v_d': 0.5, 'scenario.w_d': 0.5, 'scenario.ref_x0': 1.0, 'scenario.ref_y0': 0.0,
          'scenario.ref_theta0': math.pi / 2}


def test_a_circle_is_laid_out_over_the_duration_evenly_on_the_circle():
    """r = v/w = 1 m about the origin from (1, 0) heading +y; 20 s at 0.5 m/s = 10 m: more than
    a lap (2 pi m), so the path goes round again instead of stopping after the first."""
    cfg = load_config(None, CIRCLE)
    path = plan_path(build_reference(cfg).tp, 20.0)
    assert path.shape == (201, 3) and path.flags['C_CONTIGUOUS']  # 10 m / 0.05 m + 1
    assert np.allclose(np.hypot(path[:, 0], path[:, 1]), 1.0, atol=1e-6)
    step = np.hypot(*np.diff(path[:, :2], axis=0).T)
    chord = 2 * math.sin(PATH_SPACING / 2)  # 0.05 m of arc on the unit circle
    assert np.allclose(step, chord, rtol=1e-3)
    tangent = np.arctan2(path[:, 1], path[:, 0]) + math.pi / 2  # heading of a CCW circle
    assert np.allclose(np.angle(np.exp(1j * (path[:, 2] - tangent))), 0.0, atol=1e-6)
    end = 10.0  # rad travelled: x = cos 10, y = sin 10
    assert path[-1, :2] == pytest.approx((math.cos(end), math.sin(end)), abs=1e-6)


def test_a_timed_path_spans_its_own_samples_and_ends_at_its_end():
    cfg = load_config(None, {'scenario.trajectory': 'path', 'scenario.v_d': 0.5})
    ref = build_reference(cfg, points=np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]]))
    t0, t1 = plan_span(ref.tp, 999.0)  # the duration does not matter for a path
    assert t0 == 0.0 and t1 == pytest.approx(ref.timed.t[-1])
    path = plan_path(ref.tp, 999.0)
    assert path[0, :2] == pytest.approx((0.0, 0.0), abs=1e-9)
    assert path[-1, :2] == pytest.approx((2.0, 1.0), abs=1e-6)
    length = np.hypot(*np.diff(path[:, :2], axis=0).T).sum()
    assert length == pytest.approx(ref.timed.length, rel=1e-3)  # the timed curve's own length
    assert np.hypot(*np.diff(path[:, :2], axis=0).T).max() <= PATH_SPACING + 1e-9


def test_same_plan_tells_a_new_trajectory_from_a_repeat():
    tp = build_reference(load_config(None, CIRCLE)).tp
    assert same_plan(tp, tp.copy()) and not same_plan(tp, None)
    other = tp.copy()
    other[4] += 0.1
    assert not same_plan(tp, other)


def test_bad_spacing_and_duration_are_refused_by_name():
    tp = build_reference(load_config(None, CIRCLE)).tp
    with pytest.raises(ValueError, match='spacing'):
        plan_path(tp, 1.0, spacing=0.0)
    with pytest.raises(ValueError, match='scenario.duration'):
        plan_path(tp, math.nan)


@pytest.mark.parametrize('name', ['rpp', 'graceful', 'mppi'])
def test_the_follower_latches_goal_reached_until_a_new_path(name):
    """Walked along a short straight path to its goal pose every follower says GOAL_REACHED;
    then a pose off the goal heading still gets (0, 0, GOAL_REACHED) until set_path."""
    cfg = load_config(None, {'controller.name': name})
    f = Follower(name, follower_params(cfg))
    path = np.column_stack((np.linspace(0.0, 1.0, 21), np.zeros(21), np.zeros(21)))
    def walk():  # along the path to its end: the goal is near along the path too (path_follow)
        for x in np.linspace(0.0, 0.95, 20):
            f.step(float(x), 0.0, 0.0, 0.2, 0.0, 0.02)
    f.set_path(path)
    walk()
    assert f.step(1.0, 0.0, 0.0, 0.0, 0.0, 0.02)[2] == GOAL_REACHED
    assert f.step(1.0, 0.0, 1.0, 0.0, 0.0, 0.02) == (0.0, 0.0, GOAL_REACHED)  # 1 rad off
    f.set_path(path)
    assert f.step(1.0, 0.0, 1.0, 0.0, 0.0, 0.02)[2] != GOAL_REACHED  # a new path: awake again


def test_mppi_in_the_follower_is_reproducible_from_its_fixed_seed():
    cfg = load_config(None, {'controller.name': 'mppi'})
    path = np.column_stack((np.linspace(0.0, 3.0, 61), np.zeros(61), np.zeros(61)))
    runs = []
    for _ in range(2):
        f = Follower('mppi', follower_params(cfg))
        f.set_path(path)
        runs.append([f.step(0.0, 0.1 * k / 10, 0.0, 0.1, 0.0, 0.02) for k in range(5)])
    assert runs[0] == runs[1]

"""Tests of the MATLAB-style particle swarm optimiser (diffbot_interception.core.pso)."""
import dataclasses
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from diffbot_interception.core.pso import (
    STOP_REASONS,
    PSOOptions,
    PSOResult,
    _neighbourhood_best,
    enforce_bounds,
    particleswarm,
    velocity_update,
)


def sphere(X):
    return np.sum(X ** 2, axis=1)


def rosenbrock(X):
    return 100.0 * (X[:, 1] - X[:, 0] ** 2) ** 2 + (1.0 - X[:, 0]) ** 2


def rastrigin(X):
    return 10.0 * X.shape[1] + np.sum(X ** 2 - 10.0 * np.cos(2 * np.pi * X), axis=1)


class Recorder:
    """Wraps an objective; records every batch and asserts it lies within bounds."""

    def __init__(self, fun, lb, ub):
        self.fun, self.lb, self.ub, self.batches = fun, np.asarray(lb), np.asarray(ub), []

    def __call__(self, X):
        assert np.all(X >= self.lb) and np.all(X <= self.ub), "position out of bounds"
        self.batches.append(X.copy())
        return self.fun(X)


# --- known minima -------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(10))
def test_sphere_5d_reaches_minimum_with_defaults(seed):
    lb, ub = -5 * np.ones(5), 5 * np.ones(5)
    res = particleswarm(Recorder(sphere, lb, ub), lb, ub, seed=seed)
    assert res.fun < 1e-6 and res.stop_reason == "stall"


def test_rosenbrock_2d_reaches_minimum():
    # default swarm (20) meets 1e-2 on ~2/3 of seeds, 40 particles on 99/100
    lb, ub = [-2.0, -2.0], [2.0, 2.0]
    res = particleswarm(Recorder(rosenbrock, lb, ub), lb, ub, seed=2,
                        options=PSOOptions(swarm_size=40))
    np.testing.assert_allclose(res.x, [1.0, 1.0], atol=1e-2)


def test_rastrigin_2d_reaches_global_minimum():
    # default options; ~94 % of seeds reach the global minimum (others a local one)
    lb, ub = [-5.12, -5.12], [5.12, 5.12]
    res = particleswarm(Recorder(rastrigin, lb, ub), lb, ub, seed=3)
    assert res.fun < 1e-3
    np.testing.assert_allclose(res.x, [0.0, 0.0], atol=1e-2)


def test_documented_inertia_rule_stalls_far_from_minimum_more_often():
    """Why inertia_update defaults to MATLAB's code: the page's rule stalls at W_max."""
    lb, ub = -5 * np.ones(5), 5 * np.ones(5)
    fails = {mode: sum(particleswarm(sphere, lb, ub, seed=s, options=PSOOptions(
        inertia_update=mode)).fun > 1e-6 for s in range(20))
        for mode in ("every_iteration", "on_improvement")}
    assert fails["every_iteration"] == 0 and fails["on_improvement"] >= 10


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(1e-3, 1e3)), min_size=1,
                max_size=4), st.integers(0, 2 ** 32 - 1))
def test_every_evaluated_position_within_bounds(boxes, seed):
    lb = np.array([a for a, _ in boxes])
    ub = lb + np.array([w for _, w in boxes])
    rec = Recorder(lambda X: np.sum((X - ub - 1.0) ** 2, axis=1), lb, ub)  # pulls outward
    res = particleswarm(rec, lb, ub, seed=seed, options=PSOOptions(max_iterations=15))
    assert np.all(res.x >= lb) and np.all(res.x <= ub)
    assert len(rec.batches) == res.iterations + 1


# --- determinism and batch contract --------------------------------------------------

def _run(seed):
    lb, ub = [-5.12] * 3, [5.12] * 3
    return particleswarm(rastrigin, lb, ub, seed=seed, options=PSOOptions(max_iterations=40))


def test_same_seed_gives_identical_result():
    a, b = _run(7), _run(7)
    assert np.array_equal(a.x, b.x) and a.fun == b.fun
    assert np.array_equal(a.history, b.history) and a.evaluations == b.evaluations
    c, d = _run(np.random.default_rng(7)), _run(np.random.default_rng(7))
    assert np.array_equal(c.history, d.history) and np.array_equal(c.x, d.x)


def test_different_seeds_give_different_results():
    a, b = _run(7), _run(8)
    assert not np.array_equal(a.history, b.history)


def test_objective_called_once_per_iteration_with_whole_swarm():
    lb, ub = [0.0] * 3, [1.0] * 3
    rec = Recorder(sphere, lb, ub)
    res = particleswarm(rec, lb, ub, seed=0, options=PSOOptions(max_iterations=12))
    assert len(rec.batches) == res.iterations + 1 == 13
    assert all(X.shape == (30, 3) for X in rec.batches)  # min(100, 10 * nvars)
    assert res.evaluations == 13 * 30
    assert res.history.shape == (13,)
    assert np.all(np.diff(res.history) <= 0)
    assert isinstance(res, PSOResult) and res.x.shape == (3,)


def test_initial_swarm_rows_come_first():
    lb, ub = [0.0, 0.0], [10.0, 10.0]
    rows = np.array([[1.0, 2.0], [3.0, 4.0]])
    rec = Recorder(sphere, lb, ub)
    particleswarm(rec, lb, ub, seed=0, initial_swarm=rows, options=PSOOptions(max_iterations=1))
    np.testing.assert_array_equal(rec.batches[0][:2], rows)
    assert rec.batches[0].shape == (20, 2)
    with pytest.raises(ValueError, match="initial_swarm"):
        particleswarm(sphere, lb, ub, initial_swarm=[1.0, 2.0])
    with pytest.raises(ValueError, match="initial_swarm"):
        particleswarm(sphere, lb, ub, initial_swarm=[[11.0, 2.0]])


# --- stop reasons --------------------------------------------------------------------

def test_stop_max_iterations():
    res = particleswarm(sphere, [-1, -1], [1, 1], seed=0, options=PSOOptions(max_iterations=3))
    assert (res.stop_reason, res.iterations, res.history.size) == ("max_iterations", 3, 4)


@pytest.mark.parametrize("tol", [1e-6, 0.0])
def test_stop_stall_on_flat_function(tol):
    # MATLAB's window: first checked at k = m + 1, comparing h[k - m + 1] with h[k]
    res = particleswarm(lambda X: np.zeros(len(X)), [-1, -1], [1, 1], seed=0,
                        options=PSOOptions(function_tolerance=tol))
    assert res.stop_reason == "stall" and res.iterations == 21
    assert "function_tolerance" in res.message


def test_stall_needs_the_whole_window_below_tolerance():
    calls = []

    def improves_until_30(X):  # best drops by 1e-3 per iteration up to iteration 30
        calls.append(1)
        return np.full(len(X), 1.0 - 1e-3 * min(len(calls), 31))
    res = particleswarm(improves_until_30, [-1, -1], [1, 1], seed=0)
    # the window h[k-19..k] (20 values) is first flat at k = 30 + 19
    assert res.stop_reason == "stall" and res.iterations == 49
    assert res.history[30] < res.history[29] and res.history[49] == res.history[30]


def test_stop_max_evaluations_never_exceeded():
    opts = PSOOptions(swarm_size=10, max_evaluations=95)
    res = particleswarm(sphere, [-1, -1], [1, 1], seed=0, options=opts)
    assert res.stop_reason == "max_evaluations"
    assert res.evaluations == 90 and res.iterations == 8


def test_stop_time_limit():
    def slow(X):
        time.sleep(0.005)
        return sphere(X)
    t0 = time.perf_counter()
    res = particleswarm(slow, [-1, -1], [1, 1], seed=0, options=PSOOptions(time_limit=0.05))
    assert res.stop_reason == "time_limit"
    assert time.perf_counter() - t0 < 1.0


def test_stop_by_callback_and_state_contents():
    states = []
    res = particleswarm(sphere, [-1, -1], [1, 1], seed=0,
                        callback=lambda s: states.append(s) or s.iteration == 4)
    assert res.stop_reason == "callback" and res.iterations == 4
    assert [s.iteration for s in states] == [0, 1, 2, 3, 4]
    assert [s.evaluations for s in states] == [20 * (k + 1) for k in range(5)]
    assert [s.best_cost for s in states] == list(res.history)
    assert np.array_equal(states[-1].best_position, res.x)
    with pytest.raises(dataclasses.FrozenInstanceError):
        states[0].iteration = 9  # frozen


def test_all_stop_reasons_are_documented():
    assert set(STOP_REASONS) == {"max_iterations", "stall", "max_evaluations",
                                 "time_limit", "callback"}


# --- adaptation rules (MATLAB) --------------------------------------------------------

@pytest.mark.parametrize("mode", ["every_iteration", "on_improvement"])
def test_inertia_neighbourhood_and_stall_counter_follow_matlab_rules(mode):
    states = []
    particleswarm(rastrigin, [-5.12] * 4, [5.12] * 4, seed=5, callback=states.append,
                  options=PSOOptions(max_iterations=150, inertia_update=mode))
    n, n_min = 40, 10
    assert (states[0].inertia, states[0].neighbourhood_size, states[0].stall_counter) == (
        1.1, n_min, 0)
    for prev, cur in zip(states, states[1:]):
        improved = cur.best_cost < prev.best_cost
        if improved:
            assert cur.stall_counter == max(0, prev.stall_counter - 1)
            assert cur.neighbourhood_size == n_min
        else:
            assert cur.stall_counter == prev.stall_counter + 1
            assert cur.neighbourhood_size == min(prev.neighbourhood_size + n_min, n)
        c = cur.stall_counter
        factor = 2.0 if c < 2 else 0.5 if c > 5 else 1.0
        if not improved and mode == "on_improvement":
            factor = 1.0
        assert cur.inertia == min(max(prev.inertia * factor, 0.1), 1.1)
    assert any(s.inertia < 1.1 for s in states) and any(
        b.inertia > a.inertia for a, b in zip(states, states[1:]))  # halved and doubled


def test_full_neighbourhood_gives_global_best_and_small_one_mixes():
    rng = np.random.default_rng(0)
    f = rng.random(8)
    X = rng.random((8, 3))
    g = _neighbourhood_best(rng, f, X, 8)
    assert np.array_equal(g, np.repeat(X[[np.argmin(f)]], 8, axis=0))
    g2 = _neighbourhood_best(rng, f, X, 2)
    for i in range(8):  # own best or a better one
        j = next(j for j in range(8) if np.array_equal(g2[i], X[j]))
        assert f[j] <= f[i]


def test_velocity_update_equation_28_and_bounds():
    v, x, p, g = (np.full((1, 2), a) for a in (1.0, 0.0, 2.0, -1.0))
    u1, u2 = np.array([[0.5, 1.0]]), np.array([[1.0, 0.0]])
    np.testing.assert_allclose(velocity_update(v, x, p, g, 0.5, 1.49, 1.49, u1, u2),
                               [[0.5 + 1.49 - 1.49, 0.5 + 2 * 1.49]])
    xb, vb = enforce_bounds(np.array([[-2.0, 0.5, 3.0]]), np.array([[-1.0, 0.2, 1.0]]),
                            np.zeros(3), np.ones(3))
    np.testing.assert_array_equal(xb, [[0.0, 0.5, 1.0]])
    np.testing.assert_array_equal(vb, [[0.0, 0.2, 0.0]])


# --- non-finite costs -----------------------------------------------------------------

def test_nonfinite_regions_never_become_best():
    def poisoned(X):
        f = np.sum((X + 1.0) ** 2, axis=1)  # unconstrained minimum at (-1, -1)
        f[X[:, 0] < 0] = np.nan
        f[(X[:, 0] >= 0) & (X[:, 1] < -0.5)] = -np.inf
        f[(X[:, 0] >= 0) & (X[:, 1] > 2.5)] = np.inf
        return f
    states = []
    res = particleswarm(poisoned, [-3, -3], [3, 3], seed=4, callback=states.append)
    assert np.isfinite(res.fun) and np.all(np.isfinite(res.history))
    assert res.x[0] >= 0 and -0.5 <= res.x[1] <= 2.5
    np.testing.assert_allclose(res.x, [0.0, -0.5], atol=1e-3)
    assert all(np.isfinite(s.best_cost) for s in states)


def test_all_nonfinite_keeps_going_and_reports():
    res = particleswarm(lambda X: np.full(len(X), np.nan), [0, 0], [1, 1], seed=0,
                        options=PSOOptions(max_iterations=30))
    assert res.fun == np.inf and np.all(np.isnan(res.x))
    assert res.stop_reason == "max_iterations" and res.iterations == 30
    assert "no finite cost found" in res.message


def test_late_finite_cost_is_found_after_nonfinite_start():
    calls = []

    def late(X):
        calls.append(1)
        return np.full(len(X), np.inf) if len(calls) < 3 else sphere(X)
    res = particleswarm(late, [-1, -1], [1, 1], seed=0, options=PSOOptions(max_iterations=10))
    assert np.isinf(res.history[:2]).all() and np.isfinite(res.fun)


# --- validation -----------------------------------------------------------------------

@pytest.mark.parametrize("field, value", [
    ("swarm_size", 1), ("swarm_size", 2.5), ("swarm_size", True),
    ("inertia_range", (1.1, 0.1)), ("inertia_range", (0.0, 1.0)), ("inertia_range", 1.0),
    ("self_adjustment", -1.0), ("social_adjustment", float("nan")),
    ("min_neighbourhood_fraction", 1.5), ("max_iterations", 0),
    ("max_stall_iterations", 0), ("function_tolerance", -1e-6),
    ("max_evaluations", 0), ("time_limit", 0.0), ("time_limit", float("nan")),
    ("inertia_update", "sometimes"),
])
def test_options_validation_names_the_field(field, value):
    with pytest.raises(ValueError, match=f"PSOOptions.{field} must be"):
        PSOOptions(**{field: value})


@pytest.mark.parametrize("lb, ub, match", [
    ([[0.0]], [[1.0]], "1-D"), ([0.0, 0.0], [1.0], "equal"), ([], [], "non-zero"),
    ([0.0, 1.0], [1.0, 1.0], "lb < ub"), ([0.0, -np.inf], [1.0, 1.0], "finite"),
])
def test_bounds_validation(lb, ub, match):
    with pytest.raises(ValueError, match=match):
        particleswarm(sphere, lb, ub, seed=0)


def test_objective_wrong_shape_is_rejected():
    with pytest.raises(ValueError, match=r"objective must return shape \(20,\)"):
        particleswarm(lambda X: sphere(X)[:, None], [0, 0], [1, 1], seed=0)

"""The reference a run follows (core.reference, core.trajectories): path kind, anchor, goal, plan.

Pure unit tests (no graph): the path kind against path_state itself, the anchor against
rigid-motion invariants, determinism, the goal rule, the plan message round trip, the aim
radius of the strategies, and offline runs on a path file through the CLI.
"""
import math
from pathlib import Path

import numpy as np
import pytest

from diffbot_interception.core.metrics import final_stop_time
from diffbot_interception.core.params import load_config
from diffbot_interception.core.paths.timed import build_timed_path, lemniscate, pack_path, path_state, rounded_rectangle
from diffbot_interception.core.reference import (
    build_reference,
    offline_anchor,
    path_samples,
    reference_polyline,
    replan_reference,
)
from diffbot_interception.core.simulate import simulate
from diffbot_interception.core.trajectories import (
    ANCHORED,
    PATH_START,
    goal_reached,
    goal_step,
    reference_end,
    reference_state,
    unicycle_arc,
)
from diffbot_interception.core.transform import desired_orientation
from diffbot_interception.testing.graph import run_diffbot

ROOT = Path(__file__).resolve().parents[2]
PATH_CFG = {'scenario.trajectory': 'path', 'scenario.v_d': 1.0, 'perturbation.enabled': False}


def path_cfg(**over):
    return load_config(None, {**PATH_CFG, **over})


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def test_path_kind_is_path_state_of_the_packed_samples():
    cfg = path_cfg()
    pts = lemniscate(2.0, 300)
    ref = build_reference(cfg, pts)
    pv = pack_path(build_timed_path(pts, 1.0, dt=cfg.scenario.dt_control))
    assert np.array_equal(ref.tp[PATH_START:], pv)
    for t in np.concatenate(([-1.0, 0.0, ref.timed.t_end, ref.timed.t_end + 5.0],
                             np.random.default_rng(3).uniform(0.0, ref.timed.t_end, 200))):
        assert reference_state(ref.tp, t) == path_state(pv, t)


def test_build_is_deterministic_and_a_file_equals_its_points(tmp_path):
    pts = rounded_rectangle(3.0, 2.0, 0.4, 400)
    csv = tmp_path / 'rr.csv'
    np.savetxt(csv, pts, delimiter=',', header='x,y', comments='', fmt='%.17g')
    cfg = path_cfg(**{'path.file': str(csv)})
    a, b = build_reference(cfg, pts), build_reference(cfg, pts.copy())
    assert a.tp.tobytes() == b.tp.tobytes() == build_reference(cfg).tp.tobytes()


@pytest.mark.parametrize('trajectory', ['circle', 'figure_eight', 'path'])
def test_anchor_moves_the_reference_rigidly_onto_the_robot(trajectory):
    cfg = path_cfg(**{'scenario.trajectory': trajectory, 'scenario.anchor': 'robot',
                      'scenario.x0': -3.0, 'scenario.y0': 7.5, 'scenario.theta0': 2.5})
    pts = lemniscate(1.5, 200) if trajectory == 'path' else None
    free, moved = build_reference(cfg, pts), build_reference(cfg, pts, offline_anchor(cfg))
    assert free.tp[ANCHORED] == 0.0 and moved.tp[ANCHORED] == 1.0
    start = reference_state(moved.tp, 0.0)
    assert start[:2] == pytest.approx((-3.0, 7.5), abs=1e-12)
    assert wrap(start[2] - 2.5) == pytest.approx(0.0, abs=1e-12)
    t = np.linspace(0.0, 6.0, 61)
    a = np.array([reference_state(free.tp, tk) for tk in t])
    b = np.array([reference_state(moved.tp, tk) for tk in t])
    dist = lambda s: np.hypot(*(s[:, None, :2] - s[None, :, :2]).T)  # noqa: E731 (a local callable kept short)
    np.testing.assert_allclose(dist(b), dist(a), atol=1e-9)  # shape kept
    turn = wrap(b[:, 2] - a[:, 2])
    np.testing.assert_allclose(turn, turn[0], atol=1e-9)  # turned as a whole
    np.testing.assert_array_equal(b[:, 3:], a[:, 3:])  # twist is frame-free
    if trajectory == 'path':
        poly = reference_polyline(moved, None)
        assert poly[0] == pytest.approx(start[:2], abs=1e-12)


def test_world_anchor_leaves_the_paper_circle_bit_identical(paper_yaml):
    cfg = load_config(paper_yaml, {'scenario.duration': 1.0})
    tp = build_reference(cfg, anchor_pose=offline_anchor(cfg)).tp
    assert offline_anchor(cfg) is None and tp.shape == (PATH_START,)
    for t in (0.0, 0.7, 3.3):  # eq. (29) exactly as before the anchor existed
        assert reference_state(tp, t) == unicycle_arc(4.0, 0.0, math.pi / 2, 4.0, 1.0, t) + (
            4.0, 1.0, 0.0, 0.0)
    assert reference_state(tp, 0.7)[:2] == pytest.approx((4 * math.cos(0.7), 4 * math.sin(0.7)))


def test_goal_is_the_held_end_within_the_tolerance():
    cfg = path_cfg()
    ref = build_reference(cfg, rounded_rectangle(2.0, 1.0, 0.3, 200))
    t_end, gx, gy = reference_end(ref.tp)
    assert t_end == pytest.approx(ref.timed.t[-1], abs=1e-12)
    assert (gx, gy) == pytest.approx(tuple(ref.timed.final_pose[:2]), abs=1e-12)
    end = (t_end, gx, gy)
    assert not goal_reached(end, t_end - 0.001, gx, gy, 0.05)  # still moving
    assert goal_reached(end, t_end, gx + 0.03, gy - 0.03, 0.05)
    assert not goal_reached(end, t_end + 9.0, gx + 0.05, gy + 0.01, 0.05)
    assert reference_end(build_reference(load_config(None)).tp) is None  # a curve never ends
    t = np.arange(0.0, t_end + 1.0, 0.001)
    xy = np.column_stack((np.full_like(t, gx + 0.2), np.full_like(t, gy)))
    xy[t >= t_end + 0.5] = (gx, gy)
    assert t[goal_step(end, t, xy, 0.05)] == pytest.approx(t_end + 0.5, abs=1.5e-3)
    assert goal_step(None, t, xy, 0.05) is None


def test_replan_continues_the_speed_and_restarts_nearest_the_robot():
    cfg = path_cfg()
    old = build_reference(cfg, lemniscate(2.0, 400))
    t_now = 4.0
    x, y, _, v = reference_state(old.tp, t_now)[:4]
    new = replan_reference(cfg, old, lemniscate(2.0, 400) + [0.0, 0.05], t_now, (x, y))
    after = reference_state(new.tp, t_now)
    assert after[3] == pytest.approx(v, abs=1e-9)
    assert math.hypot(after[0] - x, after[1] - y) <= 0.05 + 1e-6  # the new path's point nearest
    v_next = reference_state(new.tp, t_now + cfg.scenario.dt_control)[3]
    assert abs(v_next - v) <= cfg.path.max_accel * cfg.scenario.dt_control * (1 + 1e-9)
    first = replan_reference(cfg, None, lemniscate(2.0, 400), 1.5)  # no path before: from its start
    assert first.timed.t0 == 1.5 and reference_state(first.tp, 1.5)[3] == 0.0


def test_plan_message_round_trip():
    from std_msgs.msg import Float64MultiArray

    from diffbot_interception.wire.messages import fill_plan, plan_of
    tp = build_reference(path_cfg(), lemniscate(2.0, 100)).tp
    msg = Float64MultiArray()
    fill_plan(msg, tp, 1_797_000_123_456_789_012)
    back, epoch = plan_of(msg)
    assert epoch == 1_797_000_123_456_789_012 and back.tobytes() == tp.tobytes()
    other = Float64MultiArray()
    other.data = [1.0, 2.0, 3.0]
    assert plan_of(other) is None  # someone else's array on that topic


def test_plan_bytes_are_the_message_fill_plan_fills():
    """The reference node publishes /reference_plan as CDR bytes written with numpy
    (wire.messages.plan_bytes): rclpy reads them as the message fill_plan fills, for a real
    reference and an empty one; only Fast CDR's padding may differ, so the lengths match."""
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import Float64MultiArray

    from diffbot_interception.wire.messages import fill_plan, plan_bytes, plan_of
    for tp in (build_reference(path_cfg(), lemniscate(2.0, 300)).tp, np.zeros(0)):
        msg = Float64MultiArray()
        fill_plan(msg, tp, 1_797_000_123_456_789_012)
        data = plan_bytes(tp, 1_797_000_123_456_789_012)
        assert len(data) == len(serialize_message(msg))
        back = deserialize_message(data, Float64MultiArray)
        assert back == msg
    # an empty trajectory (the epoch's 2 values only) is not a plan: plan_of refuses it
    assert plan_of(deserialize_message(plan_bytes(np.zeros(0), 7), Float64MultiArray)) is None


def test_plan_of_cdr_reads_what_rclpy_reads_and_refuses_what_plan_of_refuses():
    """The nodes read /reference_plan raw (wire.messages.plan_of_cdr): the same (tp, epoch)
    as plan_of on rclpy's message, from our numpy bytes and from rclpy's own serialization
    (labels of every length, so every padding); None for another publisher's array, a
    second dimension, non-finite values, an empty plan and truncated bytes."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from diffbot_interception.wire.messages import fill_plan, plan_bytes, plan_of, plan_of_cdr
    epoch = 1_797_000_123_456_789_012
    for tp in (build_reference(path_cfg(), lemniscate(2.0, 300)).tp, np.arange(5.0)):
        msg = Float64MultiArray()
        fill_plan(msg, tp, epoch)
        want_tp, want_epoch = plan_of(msg)
        for data in (plan_bytes(tp, epoch), serialize_message(msg)):
            got_tp, got_epoch = plan_of_cdr(data)
            assert got_epoch == want_epoch == epoch and got_tp.tobytes() == want_tp.tobytes()
            assert got_tp.flags.writeable and got_tp.dtype == np.float64
            for cut in (3, 12, len(data) // 2, len(data) - 1):
                assert plan_of_cdr(data[:cut]) is None
    for label in ('', 'x', 'xy', 'xyz', 'not_the_plan'):  # another publisher's array
        other = Float64MultiArray()
        other.layout.dim = [MultiArrayDimension(label=label, size=5, stride=5)]
        other.data = [1.0, 2.0, 3.0, 4.0, 5.0]
        assert plan_of_cdr(serialize_message(other)) is None
    two = Float64MultiArray()
    fill_plan(two, np.arange(5.0), epoch)
    two.layout.dim = list(two.layout.dim) + [MultiArrayDimension(label='b', size=1, stride=1)]
    assert plan_of_cdr(serialize_message(two)) is None
    bad = Float64MultiArray()
    fill_plan(bad, np.array([0.0, math.nan, 1.0]), epoch)
    assert plan_of(bad) is None and plan_of_cdr(serialize_message(bad)) is None
    assert plan_of_cdr(plan_bytes(np.zeros(0), 7)) is None and plan_of_cdr(b'') is None


def test_aim_radius_blends_continuously_into_the_reference_heading():
    th_r, x_r, y_r = 0.4, 1.0, 2.0
    for code in (1, 2):  # line of sight (aims at the reference), interception (virtual reference)
        for d, expect in ((0.0, th_r), (0.01, None), (0.02, None)):
            x, y = x_r - d * math.cos(2.0), y_r - d * math.sin(2.0)  # aim direction 2.0 rad
            th = desired_orientation(code, x, y, x_r, y_r, th_r, x_r, y_r, 0.01)
            if expect is not None:
                assert th == expect
            else:
                assert th == pytest.approx(2.0, abs=1e-12)
        halfway = desired_orientation(code, x_r - 0.005 * math.cos(2.0), y_r - 0.005 * math.sin(2.0),
                                      x_r, y_r, th_r, x_r, y_r, 0.01)
        assert halfway == pytest.approx(th_r + 0.5 * (2.0 - th_r), abs=1e-12)
        just = desired_orientation(code, x_r - 0.01 * (1 - 1e-9) * math.cos(2.0),
                                   y_r - 0.01 * (1 - 1e-9) * math.sin(2.0), x_r, y_r, th_r, x_r, y_r, 0.01)
        assert just == pytest.approx(2.0, abs=1e-6)  # no jump at the radius


def test_aim_radius_leaves_the_paper_scenario_unchanged(paper_yaml):
    for strategy in ('line_of_sight', 'interception'):
        cfg = load_config(paper_yaml, {'strategy.name': strategy})
        a, b = simulate(cfg), simulate(cfg.replace(**{'strategy.aim_radius': 0.0}))
        assert np.array_equal(a.state, b.state) and a.J_own[0] == b.J_own[0], strategy


def test_offline_path_run_follows_and_stops_at_the_goal(tmp_path):
    from diffbot_interception.tools.simulation import simulate_combo
    csv = tmp_path / 'rr.csv'
    np.savetxt(csv, rounded_rectangle(2.0, 1.0, 0.3, 400) + [6.0, 2.0], delimiter=',',
               header='x,y', comments='', fmt='%.17g')
    cfg = path_cfg(**{'path.file': str(csv), 'scenario.anchor': 'robot', 'scenario.duration': 15.0})
    entry, series = simulate_combo(cfg, 'interception', 'fosmc', 'test')
    assert entry['goal']['reached'] and entry['goal']['distance'] < cfg.path.goal_tolerance
    assert series.t[-1] < 12.0 and entry['path_error']['max'] < 0.01
    assert abs(series.err[0, 2]) < 1e-12  # at rest on the reference: theta_r, not atan2(0, 0)
    assert np.abs(series.cmd[:, 1]).max() < 10.0  # no spin at the start or the held end
    assert entry['T_c'] is not None and entry['T_c'] < 0.5
    assert series.path is not None and series.path[0] == pytest.approx(series.pose[0, :2], abs=1e-9)


def test_final_stop_time_is_where_the_speed_only_falls():
    t = np.arange(10) * 0.5
    v = np.array([0.0, 0.5, 1.0, 1.0, 0.8, 1.0, 0.6, 0.3, 0.1, 0.0])
    assert final_stop_time(t, v) == 2.5
    assert final_stop_time(t, -v) == 2.5  # backwards: the same speed profile
    assert final_stop_time(t, np.ones(10)) == 0.0


def test_path_samples_are_timed_along_the_path():
    ref = build_reference(path_cfg(), rounded_rectangle(2.0, 1.0, 0.3, 400))
    t, xy, theta = path_samples(ref, 10.0)
    assert np.all(np.diff(t) >= 0) and t[0] == 0.0 and t[-1] == pytest.approx(ref.timed.t[-1])
    at = np.array([reference_state(ref.tp, tk)[:2] for tk in t])
    assert np.hypot(*(at - xy).T).max() < 0.02  # the reference passes each pose about then
    t_c, xy_c, _ = path_samples(build_reference(load_config(None)), 10.0)
    assert xy_c.shape == (401, 2) and t_c[-1] == 10.0


def diffbot(*args, cwd=ROOT):
    return run_diffbot(*args, cwd=cwd, timeout=180)


def test_cli_simulate_defaults_to_the_paper_and_follows_a_path_file(tmp_path):
    proc = diffbot('simulate', '--strategy', 'interception', '--no-perturb', '--duration', 0.5,
                   '--no-figures', '--out', tmp_path / 'paper')  # the README's example
    assert proc.returncode == 0, proc.stderr
    assert 'paper_circle.yaml' in (tmp_path / 'paper' / 'metrics.json').read_text()
    route = tmp_path / 'route.yaml'
    route.write_text('poses:\n  - [0, 0]\n  - [1, 0]\n  - [2, 0.5]\n  - [3, 0.5]\n  - [3, 0.5]\n')
    proc = diffbot('simulate', '--path', route.name, '--set', 'scenario.v_d=0.5', 'scenario.anchor=robot',
                   '--strategy', 'interception', '--controller', 'fosmc', '--no-perturb',
                   '--duration', 20, '--out', tmp_path / 'route', cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert 'warning: path: dropped 1 repeated waypoints' in proc.stdout
    import json
    run = json.loads((tmp_path / 'route' / 'metrics.json').read_text())['runs'][0]
    assert run['goal']['reached'] and run['path_error']['max'] < 0.02
    assert (tmp_path / 'route' / 'figures' / 'fig6_xy.png').stat().st_size > 1000


@pytest.mark.parametrize('args, needles', [
    (('--set', 'scenario.trajectory=path'), ("'path.file'",)),
    (('--path', 'missing.csv'), ('cannot read waypoints', 'missing.csv')),
    (('--path', 'one.csv'), ('one pose',)),
    (('--path', 'one.csv', '--set', 'scenario.v_d=0'), ("'scenario.v_d' must not be 0",)),
    (('--set', 'scenario.anchor=there'), ("'scenario.anchor'", 'world | robot')),
])
def test_cli_simulate_bad_path_input_is_one_line(tmp_path, args, needles):
    (tmp_path / 'one.csv').write_text('x,y\n1,2\n1,2\n')
    proc = diffbot('simulate', *args, '--no-figures', '--out', tmp_path / 'o', cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert 'Traceback' not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    for needle in needles:
        assert needle in proc.stderr

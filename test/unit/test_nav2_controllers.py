"""RPP, Graceful and MPPI (core/rpp.py, core/graceful.py, core/mppi*.py) against cases
derived by hand here, each number written out from the geometry, not from the core.

The closed-loop checks integrate their own unicycle (Euler, 20 ms), not the project's plant.
"""
import math
import subprocess
import sys

import numpy as np
import pytest

from diffbot_interception.core.followers import graceful as gr
from diffbot_interception.core.followers import mppi_params as mpp
from diffbot_interception.core.followers import rpp
from diffbot_interception.core.followers.mppi import Mppi, constrain_sequence, mppi_step, score, softmax_update
from diffbot_interception.core.followers.mppi_rollout import rollout_lag, rollout_nav2, savitzky_golay
from diffbot_interception.core.followers.path_follow import (
    FOLLOWING,
    GOAL_REACHED,
    NO_VALID_CONTROL,
    ROTATING,
    prepare_path,
)

DT = 0.02


def line(x1=5.0, spacing=0.05):
    """The x axis from 0 to x1 [m], yaw 0."""
    return prepare_path(np.array([[0.0, 0.0], [x1, 0.0]]), spacing)


def unicycle(step, x, y, th, n, dt=DT):
    """Our own Euler unicycle, commands applied at once: the poses (n, 3) and last status."""
    v = w = 0.0
    out = []
    status = FOLLOWING
    for _ in range(n):
        v, w, status = step(x, y, th, v, w)
        x, y, th = x + dt * v * math.cos(th), y + dt * v * math.sin(th), th + dt * w
        out.append((x, y, th))
        if status == GOAL_REACHED:
            break
    return np.array(out), status


# --- path preparation ---------------------------------------------------------------------

def test_prepare_path_resamples_and_points_yaw_along_segments():
    p = prepare_path(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), 0.25)
    assert p.shape == (9, 3)
    assert np.allclose(p[:5, 0], [0.0, 0.25, 0.5, 0.75, 1.0]) and np.allclose(p[:4, 2], 0.0)
    assert np.allclose(p[4:, 2], math.pi / 2)  # the corner pose points up the next segment
    with pytest.raises(ValueError, match='n >= 2'):
        prepare_path(np.zeros((1, 2)))


def test_pack_rejects_unknown_and_out_of_range_names():
    with pytest.raises(ValueError, match='rpp: unknown parameter.*lookahead'):
        rpp.pack_rpp({'lookahed_dist': 0.5})
    with pytest.raises(ValueError, match=r'graceful.k_phi = -1 is out of range; allowed \[0, 1000\]'):
        gr.pack_graceful({'k_phi': -1})
    with pytest.raises(ValueError, match='mppi.batch_size must be an integer'):
        mpp.pack_mppi({'batch_size': 10.5})


# --- Regulated Pure Pursuit ---------------------------------------------------------------

def rpp_call(x, y, th, path, over=None, v=0.0, w=0.0, dt=0.05):
    return rpp.rpp_step(x, y, th, v, w, dt, path, rpp.pack_rpp(over), rpp.rpp_state())


def test_rpp_curvature_of_a_lateral_offset_is_2y_over_L2():
    # robot 0.1 m left of the x axis, heading along it: the carrot lies on the axis 0.6 m
    # away, at y = -0.1 in the robot frame: kappa = 2 (-0.1) / 0.6^2 = -0.5556 1/m
    v, w, status = rpp_call(0.0, 0.1, 0.0, line())
    kappa = 2.0 * -0.1 / 0.36
    assert status == FOLLOWING
    assert v == pytest.approx(0.5) and w == pytest.approx(0.5 * kappa, rel=1e-9)


def test_rpp_curvature_regulation_below_min_radius():
    # offset 0.3: kappa = -0.6 / 0.36 = -5/3, R = 0.6 < 0.9: v = 0.5 (1 - 0.3 / 0.9) = 1/3
    v, w, _ = rpp_call(0.0, 0.3, 0.0, line())
    assert v == pytest.approx(1.0 / 3.0) and w == pytest.approx(-5.0 / 9.0)
    # with the regulation off the speed stays at desired_linear_vel
    v, w, _ = rpp_call(0.0, 0.3, 0.0, line(), {'use_regulated_linear_velocity_scaling': False})
    assert v == pytest.approx(0.5) and w == pytest.approx(-2.5 / 3.0)
    # a tighter radius is floored at regulated_linear_scaling_min_speed 0.25
    v, _, _ = rpp_call(0.0, 0.3, 0.0, line(), {'lookahead_dist': 0.45})  # R = 0.3375 m
    assert v == pytest.approx(0.25)


def test_rpp_approach_scaling_at_a_known_distance():
    # path 0..0.5 m, robot at x = 0.05 on it: the closest pose is x = 0.05, the window's
    # length 0.45 < 0.6, the last pose 0.45 m away: v = 0.5 * 0.45 / 0.6 = 0.375
    path = line(0.5)
    v, w, _ = rpp_call(0.05, 0.0, 0.0, path)
    assert v == pytest.approx(0.375) and w == 0.0
    v, _, _ = rpp_call(0.05, 0.0, 0.0, path, {'min_approach_linear_velocity': 0.4})
    assert v == pytest.approx(0.4)


def test_rpp_velocity_scaled_lookahead():
    # |v| 0.1 m/s * 1.5 s = 0.15, clipped to min_lookahead_dist 0.3: kappa = -0.2 / 0.09
    on = {'use_velocity_scaled_lookahead_dist': True}
    v, w, _ = rpp_call(0.0, 0.1, 0.0, line(), on, v=0.1)
    assert w == pytest.approx(v * -0.2 / 0.09) and v == pytest.approx(0.25)
    # |v| 0.4 * 1.5 = 0.6: the fixed default again
    v, w, _ = rpp_call(0.0, 0.1, 0.0, line(), on, v=0.4)
    assert w == pytest.approx(0.5 * -0.2 / 0.36)


def test_rpp_fixed_curvature_lookahead():
    # the carrot stays at 0.6 m, the curvature comes from the point 0.3 m away:
    # kappa = -0.2 / 0.09, R = 0.45 < 0.9: v = 0.5 (1 - 0.45 / 0.9) = 0.25, w = v kappa
    v, w, _ = rpp_call(0.0, 0.1, 0.0, line(), {'use_fixed_curvature_lookahead': True,
                                                'curvature_lookahead_dist': 0.3})
    assert v == pytest.approx(0.25) and w == pytest.approx(0.25 * -0.2 / 0.09)


def test_rpp_rotates_in_place_toward_the_path():
    # heading +90 deg across the x axis: angle to carrot -90 deg > 0.785: v = 0, w = -1.8
    # limited to w_meas - max_angular_accel dt = 0 - 3.2 * 0.05 = -0.16
    v, w, status = rpp_call(0.0, 0.0, math.pi / 2, line())
    assert (v, status) == (0.0, ROTATING) and w == pytest.approx(-0.16)
    # from w_meas = -1.7 the rate limit allows -1.8; sqrt(2 * 3.2 * pi/2) = 3.17 does not bind
    _, w, _ = rpp_call(0.0, 0.0, math.pi / 2, line(), w=-1.7)
    assert w == pytest.approx(-1.8)


def test_rpp_circle_segment_intersection():
    x, y = rpp.circle_segment_intersection(0.0, 0.0, 1.0, 0.0, 0.5)
    assert (x, y) == pytest.approx((0.5, 0.0))
    # segment (0.1, 0.2)-(1.1, 0.7), r = 0.8: the point on the segment at distance 0.8
    x, y = rpp.circle_segment_intersection(0.1, 0.2, 1.1, 0.7, 0.8)
    s = (x - 0.1) / 1.0
    assert math.hypot(x, y) == pytest.approx(0.8) and y == pytest.approx(0.2 + 0.5 * s)
    assert 0.0 < s < 1.0


def test_rpp_stops_at_the_goal_and_follows_a_line_from_an_offset():
    path = line(4.0)
    rp, st = rpp.pack_rpp(), rpp.rpp_state()
    poses, status = unicycle(lambda x, y, th, v, w: rpp.rpp_step(x, y, th, v, w, DT, path, rp, st),
                             0.0, 0.3, 0.0, 1500)
    assert status == GOAL_REACHED
    assert abs(poses[-1, 0] - 4.0) < 0.25 and abs(poses[-1, 1]) < 0.02
    assert np.abs(poses[len(poses) // 2:, 1]).max() < 0.02
    v, w, s = rpp.rpp_step(4.0, 0.0, 0.0, 0.0, 0.0, DT, path, rp, st)
    assert (v, w, s) == (0.0, 0.0, GOAL_REACHED)


def test_rpp_tracks_a_circle_exactly_in_steady_state():
    # pure pursuit on a circle of radius R: a robot on a concentric circle of radius r has
    # the centre at (0, r) in its frame; the carrot (x, y) with x^2 + y^2 = L^2 and
    # x^2 + (y - r)^2 = R^2 gives y = (L^2 + r^2 - R^2) / (2 r); the command's curvature
    # 2 y / L^2 equals 1 / r only for r = R: the steady state lies on the path itself
    a = np.linspace(-math.pi / 2, math.pi, 300)
    path = prepare_path(np.column_stack([2.0 * np.cos(a), 2.0 + 2.0 * np.sin(a)]), 0.05)
    rp, st = rpp.pack_rpp(), rpp.rpp_state()
    poses, _ = unicycle(lambda x, y, th, v, w: rpp.rpp_step(x, y, th, v, w, DT, path, rp, st),
                        0.0, -0.2, 0.0, 1000)
    radius = np.hypot(poses[:, 0], poses[:, 1] - 2.0)
    angle = np.arctan2(poses[:, 1] - 2.0, poses[:, 0])
    settled = (angle > 0.0) & (angle < 0.6 * math.pi)  # a quarter lap on, before the approach
    assert settled.sum() > 100 and np.abs(radius[settled] - 2.0).max() < 0.01


def test_rpp_far_from_the_path_gives_no_command():
    v, w, status = rpp_call(0.0, 3.0, 0.0, line())  # beyond local_extent 1.5 m
    assert (v, w, status) == (0.0, 0.0, NO_VALID_CONTROL)


# --- Graceful -----------------------------------------------------------------------------

GP = gr.pack_graceful()


def test_graceful_ego_polar_coordinates():
    # target (1, 1) facing +y, robot at the origin facing +x: los = atan2(-1, 1) = -pi/4,
    # r = sqrt 2, phi = pi/2 - pi/4 = pi/4, delta = 0 - pi/4
    r, phi, delta = gr.ego_polar(1.0, 1.0, math.pi / 2, 0.0, 0.0, 0.0)
    assert (r, phi, delta) == pytest.approx((math.sqrt(2.0), math.pi / 4, -math.pi / 4))


def test_graceful_target_straight_ahead_gives_no_turn_and_full_speed():
    v, w = gr.smooth_velocity(2.0, 0.0, 0.0, GP)  # r = 2 > slowdown_radius 1.5
    assert (v, w) == (0.5, 0.0)
    v, w = gr.smooth_velocity(0.75, 0.0, 0.0, GP)  # inside: v = 0.5 * 0.75 / 1.5
    assert v == pytest.approx(0.25) and w == 0.0


def test_graceful_curvature_of_a_known_target():
    # r = 1, phi = 0.5, delta = 0.3, k_phi = 2, k_delta = 1:
    # atan(-k_phi phi) = atan(-1) = -pi/4; proportional 0.3 + pi/4 = 1.085398;
    # feedback (1 + 2 / (1 + 1)) sin 0.3 = 2 * 0.295520 = 0.591040;
    # kappa = -(1.085398 + 0.591040) / 1 = -1.676439
    kappa = gr.smooth_curvature(1.0, 0.5, 0.3, 2.0, 1.0)
    assert kappa == pytest.approx(-1.676439, abs=1e-6)
    # v = 0.5 / (1 + 0.4 * 1.676439^2) = 0.5 / 2.124179 = 0.235385 (< 0.5 / 1.5 = 0.333);
    # w = kappa v = -0.394609
    v, w = gr.smooth_velocity(1.0, 0.5, 0.3, GP)
    assert v == pytest.approx(0.235385, abs=1e-6) and w == pytest.approx(-0.394609, abs=1e-6)


def test_graceful_angular_limit_keeps_the_curvature():
    # r = 0.2, phi = 0, delta = 0.5: kappa = -(0.5 + 3 sin 0.5) / 0.2 = -9.691383;
    # v = max(0.5 / (1 + 0.4 kappa^2), 0.1) = 0.1; w = -0.969 within 1.0; with
    # v_angular_max 0.5: w = -0.5 and v = w / kappa = 0.051593
    kappa = -(0.5 + 3.0 * math.sin(0.5)) / 0.2
    v, w = gr.smooth_velocity(0.2, 0.0, 0.5, GP)
    assert v == pytest.approx(0.1) and w == pytest.approx(0.1 * kappa)
    v, w = gr.smooth_velocity(0.2, 0.0, 0.5, gr.pack_graceful({'v_angular_max': 0.5}))
    assert w == pytest.approx(-0.5) and v == pytest.approx(-0.5 / kappa)


def test_graceful_on_the_path_drives_straight_at_the_lookahead_speed():
    # poses every 0.07 m on the x axis: the motion target is the last within max_lookahead
    # 1.0 m, x = 0.98, yaw 0: kappa = 0, v = min(0.5, 0.5 * 0.98 / 1.5) = 0.326667
    path = np.ascontiguousarray(np.column_stack([0.07 * np.arange(71), np.zeros(71), np.zeros(71)]))
    v, w, status = gr.graceful_step(0.0, 0.0, 0.0, 0.0, 0.0, path, GP, gr.graceful_state())
    assert status == FOLLOWING and v == pytest.approx(0.98 / 3.0) and w == pytest.approx(0.0, abs=1e-12)


def test_graceful_initial_rotation_toward_the_target():
    # facing +y: the target (1, 0) lies at -pi/2 >= 0.75: w = copysign(max(0.5 * pi/2, 0.25), -)
    v, w, status = gr.graceful_step(0.0, 0.0, math.pi / 2, 0.0, 0.0, line(), GP, gr.graceful_state())
    assert (v, status) == (0.0, ROTATING) and w == pytest.approx(-0.25 * math.pi)


def test_graceful_follows_a_line_from_an_offset_and_stops_at_the_goal():
    path, st = line(4.0), gr.graceful_state()
    poses, status = unicycle(lambda x, y, th, v, w: gr.graceful_step(x, y, th, v, w, path, GP, st),
                             0.0, 0.3, 0.3, 2500)
    assert status == GOAL_REACHED
    assert abs(poses[-1, 0] - 4.0) < 0.25 and np.abs(poses[len(poses) // 2:, 1]).max() < 0.02


# --- MPPI ---------------------------------------------------------------------------------

def run_mppi(over, seed, n=300, y0=0.3):
    m = Mppi(mpp.pack_mppi(over), seed)
    path = line(8.0)
    return unicycle(lambda x, y, th, v, w: m.step(x, y, th, v, w, DT, path), 0.0, y0, 0.0, n)[0]


def test_mppi_same_seed_same_output_other_seed_other_output():
    a = run_mppi({'batch_size': 200}, 7, n=40)
    b = run_mppi({'batch_size': 200}, 7, n=40)
    c = run_mppi({'batch_size': 200}, 8, n=40)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_mppi_converges_toward_a_straight_path_from_an_offset():
    # with fresh noise every call the offset of 0.3 m dies out
    poses = run_mppi({'regenerate_noises': True}, 1, n=600)
    assert np.abs(poses[300:, 1]).mean() < 0.03 and poses[-1, 0] > 4.0
    # Nav2's default draws the noise once per reset: the fixed draw biases the mean
    # command, and without a path-align critic a seed-dependent offset remains
    poses = run_mppi({}, 1, n=600)
    assert np.abs(poses[300:, 1]).mean() < 0.2 and poses[-1, 0] > 4.0
    # ... which Nav2's path align critic removes
    poses = run_mppi({'PathAlignCritic.enabled': True}, 1, n=600)
    assert np.abs(poses[300:, 1]).mean() < 0.03 and poses[-1, 0] > 4.0


def _path_window():
    return prepare_path(np.array([[0.0, 0.0], [1.5, 0.0]]), 0.1)  # 16 poses, x = 0.0 .. 1.5


def test_mppi_critics_on_hand_made_trajectory_ends():
    path, mp = _path_window(), mpp.pack_mppi()
    summ = np.array([[0.52, 0.2, 0.3, 9.0], [0.9, -0.1, -0.2, 9.0]])
    costs = np.zeros(2)
    # robot at the origin facing 1.0 rad; goal (1.5, 0) 1.5 m away: path follow on (>= 1.4),
    # path angle on (>= 0.5), goal off.  Furthest reached: trajectory 0 nearest x = 0.5
    # (index 5), trajectory 1 (searched from 5) nearest x = 0.9 (index 9): f = 9.
    # Path follow target min(9 + 6, 15) = 15 (x = 1.5); path angle target 9 + 4 = 13 (x = 1.3),
    # robot's angle to it |1.0 - 0| >= 0.785: on.
    score(0.0, 0.0, 1.0, path, 0, 16, summ, costs, mp)
    pf = [5.0 * math.hypot(0.52 - 1.5, 0.2), 5.0 * math.hypot(0.9 - 1.5, -0.1)]
    pa = [2.2 * abs(math.atan2(-0.2, 1.3 - 0.52) - 0.3), 2.2 * abs(math.atan2(0.1, 1.3 - 0.9) + 0.2)]
    assert costs == pytest.approx(np.add(pf, pa), rel=1e-12)
    # facing the target: path angle off, path follow alone
    score(0.0, 0.0, 0.0, path, 0, 16, summ, costs, mp)
    assert costs == pytest.approx(pf, rel=1e-12)
    # robot at (1.2, 0): 0.3 m from the goal, only the goal critic: 5 * mean distance
    score(1.2, 0.0, 0.0, path, 12, 16, summ, costs, mp)
    assert costs == pytest.approx([45.0, 45.0])


def test_mppi_path_align_critic_on_hand_made_points():
    path = prepare_path(np.array([[0.0, 0.0], [3.0, 0.0]]), 0.1)  # 31 poses, x = 0.0 .. 3.0
    mp = mpp.pack_mppi({'PathAlignCritic.enabled': True})
    # one trajectory ending at (2.5, 0): furthest reached index 25 >= offset 20, so the align
    # critic compares against poses 0..24.  Strided points q0 (0, 0.1), q1 (0.4, 0.1),
    # q2 (0.8, 0.2): arc lengths 0.4 and 0.4 + hypot(0.4, 0.1) = 0.812 match the poses at
    # x = 0.4 and x = 0.8; distances 0.1 and 0.2, mean 0.15: 10 * 0.15 = 1.5.
    # Path follow: target min(25 + 6, 30) = 30 (x = 3.0): 5 * 0.5 = 2.5.  Path angle: off
    # (the robot faces its target); goal: off (3 m away).
    summ = np.array([[2.5, 0.0, 0.0, 9.0, 0.0, 0.1, 0.0, 0.4, 0.1, 0.0, 0.8, 0.2, 0.0]])
    costs = np.zeros(1)
    score(0.0, 0.0, 0.0, path, 0, 31, summ, costs, mp)
    assert costs[0] == pytest.approx(2.5 + 1.5, rel=1e-12)
    score(0.0, 0.0, 0.0, path, 0, 31, summ, costs, mpp.pack_mppi())  # off by default
    assert costs[0] == pytest.approx(2.5, rel=1e-12)


def test_mppi_rollout_of_a_known_sequence():
    mp = mpp.pack_mppi({'batch_size': 1})
    seq = np.zeros((56, 2))
    seq[:, 0], seq[:, 1] = 0.1, 0.15
    noise = np.zeros((1, 56, 2))
    cv, summ, _ = mpp.mppi_scratch(mp)
    rollout_nav2(0.0, 0.0, 0.0, 0.0, 0.0, 10.0, 0.0, True, seq, noise, cv, summ, mp)
    # step 0 moves at the measured (0, 0), steps 1..55 at (0.1, 0.15) (within 3 * 0.05 and
    # 3.5 * 0.05 of 0): yaw_T = 55 * 0.05 * 0.15 = 0.4125; step k moves 0.05 * 0.1 along
    # the yaw before it, 0.0075 (k - 1)
    x = sum(0.005 * math.cos(0.0075 * (k - 1)) for k in range(1, 56))
    y = sum(0.005 * math.sin(0.0075 * (k - 1)) for k in range(1, 56))
    assert summ[0, :3] == pytest.approx([x, y, 0.4125], rel=1e-12)
    # the goal critic's mean distance to (10, 0): 0.05 * sum over the 56 points
    pts = [(sum(0.005 * math.cos(0.0075 * (k - 1)) for k in range(1, j + 1)),
            sum(0.005 * math.sin(0.0075 * (k - 1)) for k in range(1, j + 1))) for j in range(56)]
    assert summ[0, 3] == pytest.approx(np.mean([math.hypot(px - 10.0, py) for px, py in pts]), rel=1e-12)
    assert np.all(cv[0, :, 0] == 0.1)


def test_mppi_lag_rollout_against_the_exponential_response():
    mp = mpp.pack_mppi({'batch_size': 1, 'model_tau_v': 0.2, 'ax_max': 100.0, 'ax_min': -100.0})
    seq = np.zeros((56, 2))
    seq[:, 0] = 0.5
    noise, aux = np.zeros((1, 56, 2)), np.zeros(mpp.N_AUX)
    cv, summ, _ = mpp.mppi_scratch(mp)
    rollout_lag(0.0, 0.0, 0.0, 0.0, 0.0, 0.05, 9.0, 0.0, True, seq, noise, cv, summ, aux, mp)
    # v(t) = 0.5 (1 - exp(-t / 0.2)): x(2.8) = 0.5 (2.8 - 0.2 (1 - e^-14)) = 1.3 (trapezoid
    # error ~ dt^2 / 12 * |v'| range = 2e-4 * 2.5 ...)
    assert summ[0, 0] == pytest.approx(1.3, abs=1e-3)
    # delay 0.1 s, tau ~ 0, nothing sent before: targets 0, 0, then 0.5 from step 2;
    # trapezoid: 0.05 * (0.25 + 53 * 0.5) = 1.3375
    mp = mpp.pack_mppi({'batch_size': 1, 'model_tau_v': 1e-9, 'model_delay': 0.1,
                        'ax_max': 100.0, 'ax_min': -100.0})
    rollout_lag(0.0, 0.0, 0.0, 0.0, 0.0, 0.05, 9.0, 0.0, True, seq, noise, cv, summ, aux, mp)
    assert summ[0, 0] == pytest.approx(1.3375, rel=1e-9)


def test_mppi_softmax_update_with_control_cost():
    mp = mpp.pack_mppi({'batch_size': 2, 'time_steps': 3, 'temperature': 0.3, 'gamma': 0.015})
    seq = np.array([[0.2, 0.0], [0.2, 0.0], [0.2, 0.0]])
    cv = np.zeros((2, 3, 2))
    cv[0, :, 0], cv[1, :, 0] = 0.3, 0.1
    # control cost: 0.015 / 0.2^2 * sum_t 0.2 (c - 0.2) = 0.375 * 3 * (+-0.02) = +-0.0225;
    # critic costs 0 and 0.3 ln 3 + 0.045 make the totals 0.0225 and 0.3 ln 3 + 0.0225:
    # softmax weights 1 : exp(-ln 3) = 3/4, 1/4; v = 0.75 * 0.3 + 0.25 * 0.1 = 0.25
    costs = np.array([0.0, 0.3 * math.log(3.0) + 0.045])
    softmax_update(seq, cv, costs, mp)
    assert seq[:, 0] == pytest.approx([0.25, 0.25, 0.25]) and np.all(seq[:, 1] == 0.0)


def test_mppi_sequence_limits():
    mp = mpp.pack_mppi({'time_steps': 3})
    seq = np.array([[0.9, 3.0], [0.0, -3.0], [0.45, 0.0]])
    constrain_sequence(seq, mp)
    # v clipped to 0.5, then |dv| <= 3 * 0.05 = 0.15 per step; w to 1.9, |dw| <= 0.175
    assert seq == pytest.approx(np.array([[0.5, 1.9], [0.35, 1.725], [0.45, 1.55]]))


def test_mppi_rejects_arrays_of_the_wrong_shape():
    mp = mpp.pack_mppi({'batch_size': 4})
    seq, aux, noise = mpp.mppi_state(mp, 0)
    cv, summ, costs = mpp.mppi_scratch(mpp.pack_mppi({'batch_size': 5}))
    with pytest.raises(ValueError, match='do not match batch_size'):
        mppi_step(0.0, 0.0, 0.0, 0.0, 0.0, 0.02, line(), mp, seq, aux, noise, cv, summ, costs)
    with pytest.raises(ValueError, match='path must be'):
        rpp.rpp_step(0.0, 0.0, 0.0, 0.0, 0.0, 0.02, np.zeros((5, 2)), rpp.pack_rpp(), rpp.rpp_state())


def test_a_nan_input_gives_no_command_and_leaves_the_state():
    nan = float('nan')
    m = Mppi(mpp.pack_mppi({'batch_size': 20}), 0)
    m.step(0.0, 0.1, 0.0, 0.0, 0.0, DT, line())
    seq, aux = m.seq.copy(), m.aux.copy()
    assert m.step(nan, 0.1, 0.0, 0.0, 0.0, DT, line()) == (0.0, 0.0, NO_VALID_CONTROL)
    assert np.array_equal(seq, m.seq) and np.array_equal(aux, m.aux)
    assert rpp_call(0.0, 0.0, 0.0, line(), v=nan) == (0.0, 0.0, NO_VALID_CONTROL)
    st = gr.graceful_state()
    assert gr.graceful_step(0.0, nan, 0.0, 0.0, 0.0, line(), GP, st) == (0.0, 0.0, NO_VALID_CONTROL)
    assert np.array_equal(st, gr.graceful_state())


def test_savitzky_golay_keeps_a_ramp():
    # the quadratic 9-point filter reproduces a line wherever its window lies on it
    seq = np.column_stack([0.1 + 0.01 * np.arange(56), np.zeros(56)])
    aux = np.zeros(mpp.N_AUX)
    aux[mpp.A_HIST:mpp.A_HIST + 8:2] = 0.1 + 0.01 * np.arange(-4, 0)
    expected = seq.copy()
    savitzky_golay(seq, aux, 0, np.zeros((1, 56, 2)))
    assert seq[:51, 0] == pytest.approx(expected[:51, 0], abs=1e-12)
    assert aux[mpp.A_HIST + 6] == pytest.approx(0.1)  # history takes the command sent


def _batch_loop(code, poses, n, dt, path, p, st, seq, aux, noise, cv, summ, costs, out):
    """A batch simulator's loop, as the project's simulate._rollout is compiled: for each
    step, every run (state row r), its own Euler unicycle; out[r, k] = (v, w)."""
    for k in range(n):
        for r in range(poses.shape[0]):
            x, y, th = poses[r, 0], poses[r, 1], poses[r, 2]
            v, w = poses[r, 3], poses[r, 4]
            if code == 0:
                v, w, _ = rpp.rpp_step(x, y, th, v, w, dt, path, p, st[r])
            elif code == 1:
                v, w, _ = gr.graceful_step(x, y, th, v, w, path, p, st[r])
            else:
                v, w, _ = mppi_step(x, y, th, v, w, dt, path, p, seq[r], aux[r], noise[r], cv, summ, costs)
            out[r, k, 0], out[r, k, 1] = v, w
            poses[r, 0], poses[r, 1] = x + dt * v * math.cos(th), y + dt * v * math.sin(th)
            poses[r, 2], poses[r, 3], poses[r, 4] = th + dt * w, v, w


def test_the_kernels_run_in_a_compiled_batch_loop_as_per_call():
    """Each controller inside a loop compiled without numba's runtime (``_nrt=False``, as
    the batch simulator's) gives the same commands as calling it from Python."""
    import numba
    loop = numba.njit(_nrt=False)(_batch_loop)
    path, n, runs = line(4.0), 30, 2
    mp = mpp.pack_mppi({'batch_size': 50, 'model_tau_v': 0.05, 'model_delay': 0.04,
                        'PathAlignCritic.enabled': True})
    for code, p, make in ((0, rpp.pack_rpp(), rpp.rpp_state), (1, GP, gr.graceful_state),
                          (2, mp, None)):
        start = np.array([[0.0, 0.2, 0.1, 0.0, 0.0], [0.1, -0.25, -0.2, 0.0, 0.0]])
        st = np.array([make() for _ in range(runs)]) if make else np.zeros((runs, 1))
        states = [mpp.mppi_state(mp, r) for r in range(runs)]
        seq, aux, noise = (np.array([s[i] for s in states]) for i in range(3))
        cv, summ, costs = mpp.mppi_scratch(mp)
        out = np.zeros((runs, n, 2))
        loop(code, start.copy(), n, DT, path, p, st, seq, aux, noise, cv, summ, costs, out)
        for r in range(runs):
            if code == 2:
                m = Mppi(mp, r)
                call = lambda x, y, th, v, w: m.step(x, y, th, v, w, DT, path)  # noqa: B023, E731
            else:
                s_r = make()
                fn = rpp.rpp_step if code == 0 else None
                call = ((lambda x, y, th, v, w: fn(x, y, th, v, w, DT, path, p, s_r)) if code == 0 else  # noqa: B023 (called within this iteration)
                        (lambda x, y, th, v, w: gr.graceful_step(x, y, th, v, w, path, p, s_r)))  # noqa: B023 (called within this iteration)
            x, y, th, v, w = start[r]
            for k in range(n):
                v, w, _ = call(x, y, th, v, w)
                assert (v, w) == (out[r, k, 0], out[r, k, 1]), (code, r, k)
                x, y, th = x + DT * v * math.cos(th), y + DT * v * math.sin(th), th + DT * w


_SEQUENCE = """
import json, numpy as np
from diffbot_interception.core.followers.mppi import Mppi
from diffbot_interception.core.followers.mppi_params import pack_mppi
from diffbot_interception.core.followers.path_follow import prepare_path
P = prepare_path(np.array([[0.0, 0.0], [3.0, 0.0]]))
m = Mppi(pack_mppi({'batch_size': 20, 'regenerate_noises': True, 'model_tau_v': 0.05,
                    'model_delay': 0.03}), 3)
print(json.dumps([m.step(0.01 * k, 0.1, 0.0, 0.1, 0.0, 0.02, P)[:2] for k in range(5)]))
"""


def test_mppi_compiled_equals_plain_python():
    """The noise generator's uint64 arithmetic and every kernel agree bit for bit."""
    import os
    runs = [subprocess.run([sys.executable, '-c', _SEQUENCE], capture_output=True, text=True, check=True,
                           env={**os.environ, 'NUMBA_DISABLE_JIT': flag}).stdout for flag in ('0', '1')]
    assert runs[0] == runs[1] and len(runs[0]) > 50


def test_controllers_are_not_imported_by_the_simulator():
    """Their numba kernels must not be compiled or loaded by ``diffbot simulate``."""
    code = ('import sys, diffbot_interception.core.simulate, diffbot_interception.core.params; '
            'print(sorted(m for m in sys.modules if m.split(".")[-1] in '
            '("rpp", "graceful", "mppi", "mppi_rollout", "mppi_critics")))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == '[]'

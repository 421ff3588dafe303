"""Each equation of the core against an independent derivation written here in numpy.

Nothing below copies the core's formulas: the FOSMC terms are rebuilt from the Jacobian
of the sliding surface and the error model (7) (the paper's route to (22)), the error
dynamics are checked against finite differences of a simulated run, the dynamic
controller against a linear solve of (8), the trajectories against finite differences
of their own poses.
"""
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from diffbot_interception.core import controllers as ctl
from diffbot_interception.core.dynamics import dynamic_controller, perturbation, plant_step, robot_acceleration
from diffbot_interception.core.metrics import convergence_time, itse
from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.core.trajectories import pack_trajectory, reference_state
from diffbot_interception.core.transform import wrap_angle

TWO_PI = 2.0 * math.pi
FAST = settings(max_examples=150, deadline=None)

finite = st.floats(-20.0, 20.0, allow_nan=False, allow_infinity=False)
positive = st.floats(0.05, 20.0)


def np_wrap(a):
    """Reference wrap to [-pi, pi) for arrays (test-side, independent of the core)."""
    return (np.asarray(a) + np.pi) % TWO_PI - np.pi


# --- FOSMC (21)-(24) from the Jacobian of sigma and the error model (7) -------------------

def surface_jacobian(l1, l2, l3):
    """d sigma / d q_e for sigma = [l1 x_e, l2 y_e + l3 theta_e]."""
    return np.array([[l1, 0.0, 0.0], [0.0, l2, l3]])


def error_drift(th_e, v_r, w_r):
    """A_0 of (7): q_e' = A_0 + B_0 V."""
    return np.array([v_r * math.cos(th_e), v_r * math.sin(th_e), w_r])


def error_input(x_e, y_e):
    """B_0 of (7)."""
    return np.array([[-1.0, y_e], [0.0, -x_e], [0.0, -1.0]])


def fosmc_cp(l1=1.0, l2=6.0, l3=1.0, g1=0.0, g2=0.0, phi=0.5, floor=1e-9, bounded=False):
    cp = np.zeros(17)
    cp[[ctl.L1, ctl.L2, ctl.L3, ctl.G1, ctl.G2, ctl.PHI, ctl.FLOOR]] = l1, l2, l3, g1, g2, phi, floor
    cp[ctl.SCHED] = 1.0 if bounded else 0.0
    cp[ctl.CODE] = ctl.FOSMC
    return cp


fosmc_inputs = st.tuples(finite, finite, st.floats(-math.pi, math.pi), finite, finite,
                         positive, st.floats(0.0, 20.0), positive)


@FAST
@given(fosmc_inputs)
def test_fosmc_feedforward_is_minus_B_inverse_A(args):
    x_e, y_e, th_e, v_r, w_r, l1, l2, l3 = args
    J = surface_jacobian(l1, l2, l3)
    A, B = J @ error_drift(th_e, v_r, w_r), J @ error_input(x_e, y_e)
    assume(abs(np.linalg.det(B)) > 1e-2 * l1)
    v, w, guard = ctl.fosmc(x_e, y_e, th_e, v_r, w_r, fosmc_cp(l1, l2, l3))  # G = 0
    expected = np.linalg.solve(B, -A)
    np.testing.assert_allclose([v, w], expected, rtol=1e-8, atol=1e-8 * (1 + np.abs(expected).max()))
    assert guard == 0


@FAST
@given(fosmc_inputs)
def test_fosmc_sigma_star_is_B_transpose_sigma(args):
    """With G = phi I and phi huge, sat is linear and V_ff - V = sigma* exactly (22)."""
    x_e, y_e, th_e, v_r, w_r, l1, l2, l3 = args
    J = surface_jacobian(l1, l2, l3)
    B = J @ error_input(x_e, y_e)
    assume(abs(l2 * x_e + l3) > 1e-2)
    sigma = J @ np.array([x_e, y_e, th_e])
    sigma_star = B.T @ sigma
    # the paper's printed closed form of sigma* (22)
    paper = [-l1 ** 2 * x_e, l1 ** 2 * x_e * y_e - (l2 * x_e + l3) * (l2 * y_e + l3 * th_e)]
    np.testing.assert_allclose(sigma_star, paper, rtol=1e-12, atol=1e-9)
    big = 1e6
    v0, w0, _ = ctl.fosmc(x_e, y_e, th_e, v_r, w_r, fosmc_cp(l1, l2, l3))
    v1, w1, _ = ctl.fosmc(x_e, y_e, th_e, v_r, w_r, fosmc_cp(l1, l2, l3, big, big, big))
    scale = 1e-9 * (1 + abs(v0) + abs(w0) + np.abs(sigma_star).max())
    np.testing.assert_allclose([v0 - v1, w0 - w1], sigma_star, rtol=1e-8, atol=scale)


@FAST
@given(fosmc_inputs, st.floats(0.1, 50.0), st.floats(0.1, 50.0))
def test_fosmc_saturates_to_sign_outside_the_boundary_layer(args, g1, g2):
    x_e, y_e, th_e, v_r, w_r, l1, l2, l3 = args
    assume(abs(l2 * x_e + l3) > 1e-2)
    J = surface_jacobian(l1, l2, l3)
    sigma_star = (J @ error_input(x_e, y_e)).T @ (J @ np.array([x_e, y_e, th_e]))
    phi = 1e-3
    assume(np.all(np.abs(sigma_star) > 2 * phi))
    v0, w0, _ = ctl.fosmc(x_e, y_e, th_e, v_r, w_r, fosmc_cp(l1, l2, l3, phi=phi))
    v1, w1, _ = ctl.fosmc(x_e, y_e, th_e, v_r, w_r, fosmc_cp(l1, l2, l3, g1, g2, phi=phi))
    np.testing.assert_allclose([v0 - v1, w0 - w1], np.array([g1, g2]) * np.sign(sigma_star),
                               rtol=1e-9, atol=1e-9 * (1 + abs(v0) + abs(w0)))


@FAST
@given(fosmc_inputs, st.floats(0.1, 50.0), st.floats(0.1, 50.0), st.floats(0.05, 5.0))
def test_fosmc_closed_loop_surface_derivative(args, g1, g2, phi):
    """sigma' = J q_e'(7) under the law equals -B G sat(B^T sigma / phi)."""
    x_e, y_e, th_e, v_r, w_r, l1, l2, l3 = args
    assume(abs(l2 * x_e + l3) > 1e-2)
    J = surface_jacobian(l1, l2, l3)
    B = J @ error_input(x_e, y_e)
    v, w, _ = ctl.fosmc(x_e, y_e, th_e, v_r, w_r, fosmc_cp(l1, l2, l3, g1, g2, phi))
    qdot = error_drift(th_e, v_r, w_r) + error_input(x_e, y_e) @ np.array([v, w])
    s_star = B.T @ (J @ np.array([x_e, y_e, th_e]))
    expected = -B @ (np.array([g1, g2]) * np.clip(s_star / phi, -1.0, 1.0))
    np.testing.assert_allclose(J @ qdot, expected, rtol=1e-7,
                               atol=1e-7 * (1 + np.abs(J @ error_drift(th_e, v_r, w_r)).max()))


def test_fosmc_surface_derivative_by_finite_differences_along_error_model():
    """Integrate (7) under FOSMC (RK4, no limits); central differences of sigma(t)."""
    l1, l2, l3, g1, g2, phi = 1.0, 0.5, 1.0, 2.0, 3.0, 0.5
    v_r, w_r, dt = 1.5, 0.4, 1e-3
    cp = fosmc_cp(l1, l2, l3, g1, g2, phi)

    def rhs(q):
        v, w, guard = ctl.fosmc(q[0], q[1], q[2], v_r, w_r, cp)
        assert guard == 0
        return error_drift(q[2], v_r, w_r) + error_input(q[0], q[1]) @ np.array([v, w])

    q = np.array([0.5, -0.3, 0.4])
    qs = [q]
    for _ in range(1500):
        k1 = rhs(q)
        k2 = rhs(q + 0.5 * dt * k1)
        k3 = rhs(q + 0.5 * dt * k2)
        k4 = rhs(q + dt * k3)
        q = q + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        qs.append(q)
    qs = np.array(qs)
    J = surface_jacobian(l1, l2, l3)
    sigma = qs @ J.T
    fd = (sigma[2:] - sigma[:-2]) / (2 * dt)
    for k in range(1, len(qs) - 1, 7):
        B = J @ error_input(qs[k, 0], qs[k, 1])
        expected = -B @ (np.array([g1, g2]) * np.clip(B.T @ sigma[k] / phi, -1, 1))
        np.testing.assert_allclose(fd[k - 1], expected, atol=1e-4)
    assert np.abs(sigma[-1]).max() < 0.2 * np.abs(sigma[0]).max()  # and it slides to 0


@FAST
@given(finite, finite, st.floats(-math.pi, math.pi), finite, finite, positive,
       st.floats(0.0, 20.0), positive)
def test_fosmc_bounded_schedule_is_condition_24(x_e, y_e, th_e, v_r, w_r, l1, l2, l3):
    """lambda2_schedule bounded == constant schedule with lambda2 = lambda3 kappa, (24)."""
    kappa = min(l2 / l3, 1.0 / (abs(x_e) + 1.0))
    assert 0.0 <= kappa <= 1.0 / (abs(x_e) + 1.0)
    got = ctl.fosmc(x_e, y_e, th_e, v_r, w_r, fosmc_cp(l1, l2, l3, 3.0, 4.0, bounded=True))
    ref = ctl.fosmc(x_e, y_e, th_e, v_r, w_r, fosmc_cp(l1, l3 * kappa, l3, 3.0, 4.0))
    np.testing.assert_allclose(got[:2], ref[:2], rtol=1e-12, atol=1e-12)
    # (24) keeps det B = -l1 (l2 x_e + l3) away from zero: l2 x_e + l3 >= l3 / (|x_e| + 1)
    assert l3 * kappa * x_e + l3 >= l3 / (abs(x_e) + 1.0) * (1 - 1e-12)


@pytest.mark.parametrize('floor', [0.05, 0.3])
@pytest.mark.parametrize('l2, l3', [(6.0, 1.0), (2.0, 3.0)])
def test_fosmc_guard_replaces_the_singular_entry_by_the_floor(floor, l2, l3):
    """At x_e = -l3/l2 the law acts as if B_0sigma[1,1] were -floor lambda3, and reports it."""
    l1, y_e, th_e, v_r, w_r = 1.0, 0.4, -0.3, 4.0, 1.0
    eps = floor * l3  # the floor is relative to lambda3 (DESIGN.md: 0.05 lambda3)
    for x_e in (-l3 / l2, -l3 / l2 + 0.2 * eps / l2, -l3 / l2 - 0.2 * eps / l2):
        c = l2 * x_e + l3
        sign = 1.0 if c >= 0 else -1.0
        v, w, guard = ctl.fosmc(x_e, y_e, th_e, v_r, w_r, fosmc_cp(l1, l2, l3, floor=floor))
        B = np.array([[-l1, l1 * y_e], [0.0, -sign * eps]])
        A = surface_jacobian(l1, l2, l3) @ error_drift(th_e, v_r, w_r)
        np.testing.assert_allclose([v, w], np.linalg.solve(B, -A), rtol=1e-9)
        assert guard == 1


# --- error dynamics (7)/(10) along a simulated run ----------------------------------------

def _error_dynamics_residual(paper_yaml, strategy, dt):
    cfg = load_config(paper_yaml, {'scenario.duration': 5.0, 'strategy.name': strategy,
                                   'scenario.dt_control': dt, 'scenario.dt_plant': dt})
    assert cfg.perturbation.enabled  # the window [3, 4] s lies inside the run: (10)
    r = simulate(cfg)
    s, p, ref = r.state[0], r.perturb[0], r.ref
    # x_e, y_e obey (7) with the reference's heading error theta_r - theta (for every
    # strategy); theta_e' = w_r - w holds for theta_d = theta_r only.
    th = r.err[0, :, 2] if strategy == 'reference' else r.theta_e_pose[0]
    q = np.column_stack([r.err[0, :, 0], r.err[0, :, 1], th])
    v_a, w_a = s[:, 3] + p[:, 0], s[:, 4] + p[:, 1]  # actual velocities: v_c + v_e in (10)
    v_r, w_r = ref[:, 3], ref[:, 4]
    rhs = np.column_stack([q[:, 1] * w_a - v_a + v_r * np.cos(q[:, 2]),
                           -q[:, 0] * w_a + v_r * np.sin(q[:, 2]), w_r - w_a])
    fd = np.diff(q, axis=0) / dt
    fd[:, 2] = np_wrap(np.diff(q[:, 2])) / dt
    assert np.abs(p[int(3.5 / dt)]).max() > 0.1  # the perturbation was applied
    k0 = int(0.5 / dt)  # past the initial transient (commands of hundreds of m/s)
    return np.abs(fd - rhs[:-1])[k0:].max(axis=0)


@pytest.mark.parametrize('strategy', ['reference', 'interception'])
def test_error_dynamics_match_finite_differences_of_posture_error(paper_yaml, strategy):
    coarse = _error_dynamics_residual(paper_yaml, strategy, 1e-3)
    fine = _error_dynamics_residual(paper_yaml, strategy, 2.5e-4)
    assert np.all(coarse < 20 * 1e-3), coarse  # O(dt): forward difference vs (10) at t_k
    assert np.all(fine < 20 * 2.5e-4), fine
    assert np.all(fine[:2] < 0.5 * coarse[:2]), (coarse, fine)  # consistent: shrinks with dt


# --- dynamic controller and model (8), kinematics (9), perturbation (30) -----------------

robots = st.tuples(st.floats(0.05, 1.0), st.floats(0.01, 0.5), st.floats(0.5, 50.0),
                   st.floats(0.01, 10.0), st.floats(-0.5, 0.5), st.floats(0.0, 0.1),
                   st.floats(0.1, 50.0))
speeds = st.floats(-10.0, 10.0)


def accelerations_from_8(tau_r, tau_l, v, w, rp):
    """Solve (8) for (v', w') as a linear system."""
    L, R, m, I, d, I_w, m_c = rp
    M = np.diag([m + 2 * I_w / R ** 2, I + 2 * L ** 2 * I_w / R ** 2])
    rhs = np.array([(tau_r + tau_l) / R + m_c * d * w ** 2, L / R * (tau_r - tau_l) - m_c * d * w * v])
    return np.linalg.solve(M, rhs)


@FAST
@given(robots, speeds, speeds, speeds, speeds, st.floats(0.1, 200.0), st.floats(0.1, 200.0))
def test_dynamic_controller_torques_give_commanded_accelerations(rp, v_c, w_c, v, w, k_v, k_w):
    rp = np.array(rp)
    tau_r, tau_l = dynamic_controller(v_c, w_c, v, w, rp, np.array([k_v, k_w, math.nan, math.nan]))
    acc = accelerations_from_8(tau_r, tau_l, v, w, rp)
    want = [k_v * (v_c - v), k_w * (w_c - w)]
    np.testing.assert_allclose(acc, want, rtol=1e-9, atol=1e-9 * (1 + np.abs(want).max()))
    np.testing.assert_allclose(robot_acceleration(tau_r, tau_l, v, w, rp), acc, rtol=1e-9, atol=1e-9)


@FAST
@given(robots, speeds, speeds, speeds, speeds, st.floats(1e-3, 5.0))
def test_dynamic_controller_clips_at_tau_max(rp, v_c, w_c, v, w, tau_max):
    rp = np.array(rp)
    free = dynamic_controller(v_c, w_c, v, w, rp, np.array([50.0, 50.0, math.nan, math.nan]))
    tau = dynamic_controller(v_c, w_c, v, w, rp, np.array([50.0, 50.0, tau_max, math.nan]))
    np.testing.assert_allclose(tau, np.clip(free, -tau_max, tau_max), rtol=1e-12)


@FAST
@given(robots, speeds, speeds, st.floats(-4, 4), st.floats(-10, 10), st.floats(0, 10))
def test_plant_step_is_euler_of_8_and_9(rp, v, w, th, tau, t):
    rp = np.array(rp)
    L, R = rp[0], rp[1]
    qp = np.array([1.0, 3.0, 4.0, 4.0, 2.0, -math.pi, 3.0, 1.0, -math.pi, 0.0, 0.0])
    dt, x, y = 1e-3, 1.0, -2.0
    out = plant_step(x, y, th, v, w, 0.1, 0.2, tau, -0.5 * tau, t, dt, rp, qp)
    dv, dw = (4 * math.sin(2 * t - math.pi), 3 * math.sin(t - math.pi)) if 3 <= t < 4 else (0, 0)
    acc = accelerations_from_8(tau, -0.5 * tau, v, w, rp)
    want = [x + (v + dv) * math.cos(th) * dt, y + (v + dv) * math.sin(th) * dt,
            th + (w + dw) * dt, v + acc[0] * dt, w + acc[1] * dt,
            0.1 + (v + L * w) / R * dt, 0.2 + (v - L * w) / R * dt, dv, dw]
    assert abs(np_wrap(out[2] - want[2])) < 1e-12 and -math.pi <= out[2] <= math.pi
    out, want = np.delete(out, 2), np.delete(want, 2)
    np.testing.assert_allclose(out, want, rtol=1e-9, atol=1e-9)


def test_perturbation_is_equation_30_inside_the_window(paper_yaml):
    from diffbot_interception.core.dynamics import pack_perturbation
    qp = pack_perturbation(load_config(paper_yaml).perturbation)
    for t in np.linspace(0.0, 6.0, 601):
        dv, dw, dtau = perturbation(t, qp)
        if 3.0 <= t < 4.0:
            assert dv == pytest.approx(4 * math.sin(2 * t - math.pi), abs=1e-12)
            assert dw == pytest.approx(3 * math.sin(t - math.pi), abs=1e-12)
        else:
            assert dv == dw == 0.0
        assert dtau == 0.0


def test_drive_interval_repeats_controller_and_plant_per_substep():
    from diffbot_interception.core.driver import drive_interval
    rp = np.array([0.15, 0.03, 4.5, 3.0, 0.1, 0.01, 4.0])
    dp, qp = np.array([50.0, 40.0, math.nan, math.nan]), np.zeros(11)
    pp = np.zeros(13)
    pp[11] = 1.0  # torque model, no delay, odometry every step
    s0 = np.array([1.0, 2.0, 0.5, 0.3, -0.2, 0.0, 0.0])
    ref = s0.copy()
    out = drive_interval(*s0, 1.0, 0.5, np.zeros((2, 2)), 0, 5, 5, 0, 200_000, rp, rp, dp, qp, pp)
    s, first = np.array(out[:7]), out[7:]
    for j in range(5):
        tau = dynamic_controller(1.0, 0.5, ref[3], ref[4], rp, dp)
        if j == 0:
            first_ref = tau
        ref = np.array(plant_step(*ref, *tau, j * 2e-4, 2e-4, rp, qp)[:7])
    np.testing.assert_allclose(s, ref, rtol=1e-13)
    np.testing.assert_allclose(first[:2], first_ref, rtol=1e-13)


# --- wrapping (19)/(20) -------------------------------------------------------------------

@settings(max_examples=400, deadline=None)
@given(st.floats(-1e4, 1e4))
def test_wrap_angle_range_idempotent_and_congruent(a):
    w = wrap_angle(a)
    assume(abs(abs(w) - math.pi) > 1e-9)  # the +-pi boundary: see the test below
    assert -math.pi <= w < math.pi
    assert wrap_angle(w) == w
    k = (a - w) / TWO_PI
    assert abs(k - round(k)) < 1e-9 * max(1.0, abs(a))
    if -math.pi <= a < math.pi:
        assert w == a  # (19)/(20) change only out-of-range angles


@pytest.mark.parametrize('a, w', [
    (math.pi, -math.pi), (-math.pi, -math.pi), (3 * math.pi, -math.pi),
    (0.5 * math.pi + TWO_PI, 0.5 * math.pi), (-0.75 * TWO_PI, 0.25 * TWO_PI)])
def test_wrap_angle_known_values(a, w):
    assert wrap_angle(a) == pytest.approx(w, abs=1e-12)


def test_wrap_angle_boundary_ulps():
    below_pi = math.nextafter(math.pi, 0.0)
    below_minus_pi = math.nextafter(-math.pi, -4.0)
    for a in (below_pi, below_minus_pi):
        w = wrap_angle(a)
        assert -math.pi <= w < math.pi, (a, w)
        assert wrap_angle(w) == w, (a, w, wrap_angle(w))


# --- trajectories ---------------------------------------------------------------------------

def test_paper_circle_is_29_as_design_reads_it(paper_yaml):
    """x = 4 cos t, y = 4 sin t, theta = t + pi/2 for v_d = 4, w_d = 1 from (4, 0, pi/2)."""
    tp = pack_trajectory(load_config(paper_yaml).scenario)
    for t in np.linspace(0.0, 20.0, 201):
        x, y, th, v, w, dv, dw = reference_state(tp, t)
        np.testing.assert_allclose([x, y], [4 * math.cos(t), 4 * math.sin(t)], atol=1e-12)
        assert abs(np_wrap(th - (t + math.pi / 2))) < 1e-12
        assert (v, w, dv, dw) == (4.0, 1.0, 0.0, 0.0)


def _trajectory(kind, **over):
    cfg = load_config(None, {'scenario.trajectory': kind, **over})
    return pack_trajectory(cfg.scenario)


@pytest.mark.parametrize('kind, over', [
    ('figure_eight', {}),
    ('figure_eight', {'scenario.w_d': -0.7, 'scenario.eight_size': 2.5, 'scenario.ref_x0': 1.0}),
    ('line', {'scenario.v_d': 1.5, 'scenario.ref_theta0': 0.7}),
    ('line', {'scenario.v_d': -2.0}),
    ('circle', {'scenario.v_d': 2.0, 'scenario.w_d': -0.5}),
])
def test_trajectory_derivatives_match_finite_differences(kind, over):
    tp = _trajectory(kind, **over)
    h = 1e-5
    for t in np.linspace(0.1, 12.0, 60):
        st_m, st_0, st_p = (np.array(reference_state(tp, t + d)) for d in (-h, 0.0, h))
        x, y, th, v, w, dv, dw = st_0
        vel = (st_p[:2] - st_m[:2]) / (2 * h)
        assert abs(np.linalg.norm(vel) - abs(v)) < 1e-6 * (1 + abs(v))
        # the heading is the tangent (forward for v > 0, backward for v < 0)
        heading = np.array([math.cos(th), math.sin(th)])
        np.testing.assert_allclose(vel, v * heading, atol=1e-6 * (1 + abs(v)))
        assert abs(np_wrap(st_p[2] - st_m[2]) / (2 * h) - w) < 1e-5 * (1 + abs(w))
        assert abs((st_p[3] - st_m[3]) / (2 * h) - dv) < 1e-5 * (1 + abs(dv))
        assert abs((st_p[4] - st_m[4]) / (2 * h) - dw) < 1e-4 * (1 + abs(dw))


def test_figure_eight_shape():
    tp = _trajectory('figure_eight', **{'scenario.ref_x0': 1.0, 'scenario.ref_y0': -2.0})
    a = 4.0  # eight_size default; w_d = 1
    for t in np.linspace(0.0, 7.0, 50):
        x, y = reference_state(tp, t)[:2]
        np.testing.assert_allclose([x, y], [1.0 + a * math.sin(t), -2.0 + 0.5 * a * math.sin(2 * t)],
                                   atol=1e-12)


def test_figure_eight_with_zero_frequency_is_rejected():
    """The figure-eight's speed is A w_d: at w_d = 0 its heading and curvature are 0/0, so
    the loader refuses it (one line, naming the key and the allowed range); w_d = 0 is a
    valid straight line for the circle's unicycle."""
    from diffbot_interception.core.params import ConfigError
    with pytest.raises(ConfigError) as info:
        load_config(None, {'scenario.trajectory': 'figure_eight', 'scenario.w_d': 0.0})
    msg = str(info.value)
    assert "'scenario.w_d'" in msg and 'figure_eight' in msg and '(0, 50]' in msg, msg
    assert len(msg.splitlines()) == 1
    cfg = load_config(None, {'scenario.trajectory': 'circle', 'scenario.w_d': 0.0,
                             'scenario.duration': 0.01})
    r = simulate(cfg)
    assert np.isfinite(r.ref).all() and np.isfinite(r.state).all()


# --- cost (27) and convergence time (Table 5) --------------------------------------------

def test_itse_is_the_left_rectangle_integral_of_t_qe_squared():
    t = np.linspace(0.0, 2.0, 2001)
    err = np.column_stack([np.exp(-t), 0.5 * np.sin(t), 0.1 * np.ones_like(t)])
    q2 = (err ** 2).sum(axis=1)
    np.testing.assert_allclose(itse(t, err), np.sum((t * q2)[:-1] * np.diff(t)), rtol=1e-12)
    exact = np.trapezoid(t * q2, t)
    assert itse(t, err) == pytest.approx(exact, rel=2e-3)
    first_second = np.sum((t * q2)[:1000] * np.diff(t)[:1000])
    assert itse(t, err, t_end=1.0) == pytest.approx(first_second, rel=1e-12)


def test_convergence_time_is_the_last_exit_from_the_band():
    t = np.arange(0.0, 5.0, 0.01)
    e = np.zeros((t.size, 3))
    e[:, 1] = np.where(t < 1.0, 1.0, 0.0)
    e[(t > 2.0) & (t < 2.3), 2] = -0.2  # re-enters the band at 2.3
    assert convergence_time(t, e, 0.05, math.inf) == pytest.approx(2.3)
    e[(t > 4.0), 0] = 0.1  # leaves the band after t_stop: does not count
    assert convergence_time(t, e, 0.05, 4.0) == pytest.approx(2.3)
    assert math.isnan(convergence_time(t, e, 0.05, math.inf))  # still outside at the end
    assert convergence_time(t, np.zeros_like(e), 0.05, math.inf) == 0.0


def test_wheel_speed_limit_scales_the_command_and_keeps_its_curvature():
    rp = np.array([0.15, 0.03, 4.5, 3.0, 0.0, 0.0, 4.5])
    v_c, w_c, limit = 4.0, 20.0, 100.0  # wheel speeds (4 +- 3)/0.03 = 233, 33 rad/s
    k = np.array([50.0, 50.0, math.nan, limit])
    tau = dynamic_controller(v_c, w_c, 0.0, 0.0, rp, k)
    scale = limit / ((v_c + 0.15 * w_c) / 0.03)
    ref = dynamic_controller(v_c * scale, w_c * scale, 0.0, 0.0, rp, np.array([50.0, 50.0, math.nan, math.nan]))
    np.testing.assert_allclose(tau, ref, rtol=1e-12)
    inside = dynamic_controller(1.0, 1.0, 0.0, 0.0, rp, k)  # (1 +- 0.15)/0.03 < 100: untouched
    free = dynamic_controller(1.0, 1.0, 0.0, 0.0, rp, np.array([50.0, 50.0, math.nan, math.nan]))
    np.testing.assert_allclose(inside, free, rtol=0, atol=0)

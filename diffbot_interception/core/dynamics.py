"""Torque-level robot: dynamic controller, dynamic model (8), kinematics (9), perturbation (30).

Packed vectors: ``rp = [L, R, m, I, d, I_w, m_c]`` (robot, SI units),
``dp = [k_v [1/s], k_w [1/s], tau_max [N m], wheel_speed_max [rad/s]]`` (NaN = no limit), ``qp`` (see :func:`pack_perturbation`).
The plant state is ``(x [m], y [m], theta [rad], v [m/s], w [rad/s], phi_R [rad], phi_L [rad])``.

Reference: eqs. (8), (9), (30); DESIGN.md section 3 ("Dynamic controller", "Plant").
"""
import math

import numpy as np

from ._jit import kernel
from .transform import wrap_angle

RL, RR, RM, RI, RD, RIW, RMC = range(7)


def pack_robot(robot, mass_scale=1.0, inertia_scale=1.0) -> np.ndarray:
    """``rp``; the scales make the plant's true parameters differ from the nominal."""
    return np.array([robot.L, robot.R, robot.m * mass_scale, robot.I * inertia_scale,
                     robot.d, robot.I_w * inertia_scale, robot.m_c * mass_scale])


def pack_dynamics(dynamics) -> np.ndarray:
    return np.array([dynamics.k_v, dynamics.k_w, dynamics.tau_max, dynamics.wheel_speed_max])


def pack_perturbation(p) -> np.ndarray:
    """``qp = [enabled, t_start, t_end, v_amp, v_freq, v_phase, w_amp, w_freq, w_phase,
    torque_amp, torque_freq]``."""
    return np.array([1.0 if p.enabled else 0.0, p.t_start, p.t_end, p.v_amp, p.v_freq,
                     p.v_phase, p.w_amp, p.w_freq, p.w_phase, p.torque_amp, p.torque_freq])


@kernel
def perturbation(t, qp):
    """(dv [m/s], dw [rad/s], dtau [N m]) at t [s], eq. (30), inside [t_start, t_end)."""
    if qp[0] < 0.5 or t < qp[1] or t >= qp[2]:
        return 0.0, 0.0, 0.0
    return (qp[3] * math.sin(qp[4] * t + qp[5]), qp[6] * math.sin(qp[7] * t + qp[8]),
            qp[9] * math.cos(qp[10] * t))


@kernel
def wheel_speeds(v, w, rp):
    """Wheel angular speeds (omega_R, omega_L) [rad/s] of body velocity (v [m/s], w [rad/s])."""
    L, R = rp[RL], rp[RR]
    return (v + L * w) / R, (v - L * w) / R


@kernel
def dynamic_controller(v_c, w_c, v, w, rp, dp):
    """Wheel torques (tau_R, tau_L) [N m] by inverse dynamics of (8).

    a_v = k_v (v_c - v), a_w = k_w (w_c - w), after scaling (v_c, w_c) so that no wheel
    speed (v_c +- L w_c)/R exceeds wheel_speed_max;
    tau_R + tau_L = R [(m + 2 I_w/R^2) a_v - m_c d w^2],
    tau_R - tau_L = (R/L) [(I + 2 L^2 I_w/R^2) a_w + m_c d w v]; clipped at tau_max.
    """
    L, R = rp[RL], rp[RR]
    wmax = dp[3]
    if wmax == wmax:  # not NaN
        w_r, w_l = wheel_speeds(v_c, w_c, rp)
        peak = max(abs(w_r), abs(w_l))
        if peak > wmax:
            v_c, w_c = v_c * wmax / peak, w_c * wmax / peak
    a_v, a_w = dp[0] * (v_c - v), dp[1] * (w_c - w)
    total = R * ((rp[RM] + 2.0 * rp[RIW] / (R * R)) * a_v - rp[RMC] * rp[RD] * w * w)
    diff = (R / L) * ((rp[RI] + 2.0 * L * L * rp[RIW] / (R * R)) * a_w + rp[RMC] * rp[RD] * w * v)
    tau_r, tau_l = 0.5 * (total + diff), 0.5 * (total - diff)
    tmax = dp[2]
    if tmax == tmax:  # not NaN
        tau_r = max(-tmax, min(tmax, tau_r))
        tau_l = max(-tmax, min(tmax, tau_l))
    return tau_r, tau_l


@kernel
def robot_acceleration(tau_r, tau_l, v, w, rp):
    """(dv/dt [m/s^2], dw/dt [rad/s^2]) from the dynamic model, eq. (8)."""
    L, R = rp[RL], rp[RR]
    mass = rp[RM] + 2.0 * rp[RIW] / (R * R)
    inertia = rp[RI] + 2.0 * L * L * rp[RIW] / (R * R)
    dv = ((tau_r + tau_l) / R + rp[RMC] * rp[RD] * w * w) / mass
    dw = (L / R * (tau_r - tau_l) - rp[RMC] * rp[RD] * w * v) / inertia
    return dv, dw


@kernel
def plant_step(x, y, th, v, w, phi_r, phi_l, tau_r, tau_l, t, dt, rp, qp):
    """One explicit-Euler step of (8) and (9) over dt [s]; returns the new plant state.

    The perturbation (30) is added to the actual velocities that move the robot (9);
    the torque disturbance to both wheels' torques.  Also returns (dv, dw) applied.
    """
    dv_p, dw_p, dtau = perturbation(t, qp)
    acc_v, acc_w = robot_acceleration(tau_r + dtau, tau_l + dtau, v, w, rp)
    v_a, w_a = v + dv_p, w + dw_p
    rate_r, rate_l = wheel_speeds(v, w, rp)
    return (x + v_a * math.cos(th) * dt, y + v_a * math.sin(th) * dt, wrap_angle(th + w_a * dt),
            v + acc_v * dt, w + acc_w * dt, phi_r + rate_r * dt, phi_l + rate_l * dt, dv_p, dw_p)


@kernel
def plant_interval(x, y, th, v, w, p_r, p_l, v_c, w_c, t0_ns, n_sub, dtp_ns, rp_nom, rp_true, dp, qp):
    """One control period of the plant: n_sub steps of dynamic controller and plant.

    The dynamic controller (nominal ``rp_nom``) computes torques each plant step; the
    plant integrates (8)-(9) with the true ``rp_true``.  Takes and returns the plant state
    (x, y, theta, v, w, phi_R, phi_L), followed by the first step's (tau_R, tau_L, dv, dw).
    The first step is written apart so that, inlined into the batch loop, it shares
    sin/cos(theta) with the error transform of the same sample.
    """
    tau_r, tau_l = dynamic_controller(v_c, w_c, v, w, rp_nom, dp)
    x, y, th, v, w, p_r, p_l, dv, dw = plant_step(x, y, th, v, w, p_r, p_l, tau_r, tau_l,
                                                  t0_ns * 1e-9, dtp_ns * 1e-9, rp_true, qp)
    first_r, first_l = tau_r, tau_l
    for j in range(1, n_sub):
        tau_r, tau_l = dynamic_controller(v_c, w_c, v, w, rp_nom, dp)
        x, y, th, v, w, p_r, p_l, _, _ = plant_step(x, y, th, v, w, p_r, p_l, tau_r, tau_l,
                                                    (t0_ns + j * dtp_ns) * 1e-9, dtp_ns * 1e-9,
                                                    rp_true, qp)
    return x, y, th, v, w, p_r, p_l, first_r, first_l, dv, dw

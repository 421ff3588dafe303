"""Torque-level robot: dynamic controller, dynamic model (8), kinematics (9), perturbation (30).

Packed vectors (slot names below): ``rp`` the robot (SI units), ``dp`` the dynamic
controller (NaN = no limit), ``qp`` the perturbation.
The plant state is ``(x [m], y [m], theta [rad], v [m/s], w [rad/s], phi_R [rad], phi_L [rad])``.

Reference: eqs. (8), (9), (30); DESIGN.md section 3 ("Dynamic controller", "Plant").
"""
import math

import numpy as np

from diffbot_interception.core._jit import kernel
from diffbot_interception.core.transform import wrap_angle

#: rp: L [m], R [m], m [kg], I [kg m^2], d [m], I_w [kg m^2], m_c [kg]
RL, RR, RM, RI, RD, RIW, RMC = range(7)
#: dp: k_v [1/s], k_w [1/s], tau_max [N m], wheel_speed_max [rad/s]
K_V, K_W, TAU_MAX, WHEEL_SPEED_MAX = range(4)
#: qp: enabled, window [t_start, t_end) [s], dv = V_AMP sin(V_FREQ t + V_PHASE), dw likewise,
#: torque disturbance TAU_AMP cos(TAU_FREQ t)
(Q_ENABLED, Q_T_START, Q_T_END, Q_V_AMP, Q_V_FREQ, Q_V_PHASE, Q_W_AMP, Q_W_FREQ, Q_W_PHASE,
 Q_TAU_AMP, Q_TAU_FREQ) = range(11)


def pack_robot(robot, mass_scale=1.0, inertia_scale=1.0) -> np.ndarray:
    """``rp``; the scales make the plant's true parameters differ from the nominal."""
    return np.array([robot.L, robot.R, robot.m * mass_scale, robot.I * inertia_scale,
                     robot.d, robot.I_w * inertia_scale, robot.m_c * mass_scale])


def pack_dynamics(dynamics) -> np.ndarray:
    """``dp[K_V, K_W, TAU_MAX, WHEEL_SPEED_MAX]``."""
    dp = np.zeros(4)
    dp[K_V], dp[K_W] = dynamics.k_v, dynamics.k_w
    dp[TAU_MAX], dp[WHEEL_SPEED_MAX] = dynamics.tau_max, dynamics.wheel_speed_max
    return dp


def pack_perturbation(p) -> np.ndarray:
    """``qp[Q_ENABLED .. Q_TAU_FREQ]`` of ``cfg.perturbation``."""
    qp = np.zeros(11)
    qp[Q_ENABLED], qp[Q_T_START], qp[Q_T_END] = 1.0 if p.enabled else 0.0, p.t_start, p.t_end
    qp[Q_V_AMP], qp[Q_V_FREQ], qp[Q_V_PHASE] = p.v_amp, p.v_freq, p.v_phase
    qp[Q_W_AMP], qp[Q_W_FREQ], qp[Q_W_PHASE] = p.w_amp, p.w_freq, p.w_phase
    qp[Q_TAU_AMP], qp[Q_TAU_FREQ] = p.torque_amp, p.torque_freq
    return qp


@kernel
def perturbation(t, qp):
    """(dv [m/s], dw [rad/s], dtau [N m]) at t [s], eq. (30), inside [t_start, t_end)."""
    if qp[Q_ENABLED] < 0.5 or t < qp[Q_T_START] or t >= qp[Q_T_END]:
        return 0.0, 0.0, 0.0
    return (qp[Q_V_AMP] * math.sin(qp[Q_V_FREQ] * t + qp[Q_V_PHASE]),
            qp[Q_W_AMP] * math.sin(qp[Q_W_FREQ] * t + qp[Q_W_PHASE]),
            qp[Q_TAU_AMP] * math.cos(qp[Q_TAU_FREQ] * t))


@kernel
def wheel_speeds(v, w, rp):
    """Wheel angular speeds (omega_R, omega_L) [rad/s] of body velocity (v [m/s], w [rad/s])."""
    L, R = rp[RL], rp[RR]
    return (v + L * w) / R, (v - L * w) / R


@kernel
def inverse_dynamics(a_v, a_w, v, w, rp):
    """Wheel torques (tau_R, tau_L) [N m] giving accelerations (a_v [m/s^2], a_w [rad/s^2]).

    Model (8) solved for the torques at velocity (v [m/s], w [rad/s]):
    tau_R + tau_L = R [(m + 2 I_w/R^2) a_v - m_c d w^2],
    tau_R - tau_L = (R/L) [(I + 2 L^2 I_w/R^2) a_w + m_c d w v].
    """
    L, R = rp[RL], rp[RR]
    total = R * ((rp[RM] + 2.0 * rp[RIW] / (R * R)) * a_v - rp[RMC] * rp[RD] * w * w)
    diff = (R / L) * ((rp[RI] + 2.0 * L * L * rp[RIW] / (R * R)) * a_w + rp[RMC] * rp[RD] * w * v)
    return 0.5 * (total + diff), 0.5 * (total - diff)


@kernel
def dynamic_controller(v_c, w_c, v, w, rp, dp):
    """Wheel torques (tau_R, tau_L) [N m] by inverse dynamics of (8).

    a_v = k_v (v_c - v), a_w = k_w (w_c - w), after scaling (v_c, w_c) so that no wheel
    speed (v_c +- L w_c)/R exceeds wheel_speed_max; :func:`inverse_dynamics` with the
    nominal ``rp``; clipped at tau_max.
    """
    wmax = dp[WHEEL_SPEED_MAX]
    if wmax == wmax:  # not NaN
        w_r, w_l = wheel_speeds(v_c, w_c, rp)
        peak = max(abs(w_r), abs(w_l))
        if peak > wmax:
            v_c, w_c = v_c * wmax / peak, w_c * wmax / peak
    tau_r, tau_l = inverse_dynamics(dp[K_V] * (v_c - v), dp[K_W] * (w_c - w), v, w, rp)
    tmax = dp[TAU_MAX]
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

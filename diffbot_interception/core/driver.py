"""The robot's driver and its sensing: plant model, command delay, odometry noise and hold.

Two plant models stand behind the same ``cmd_vel`` in, ``odom`` out contract:

- ``torque`` (the paper's): the dynamic controller computes wheel torques by inverse
  dynamics of (8) and the plant integrates (8)-(9) (:mod:`.dynamics`);
- ``velocity_lag`` (a real driver's velocity loop): per channel y in (v, w),
  ``tau dy/dt = sat(k u(t - delay)) - y`` (static gain k) with ``|dy/dt|`` limited, integrated exactly
  over each plant step (zero-order hold of the input) by the one implementation of this
  model, :func:`.velocity_lag.lag_segment` (also what ``diffbot identify`` fits); the
  robot then moves by (9).
  Its wheel torques are those the true robot (8) needs for that acceleration (inverse
  dynamics with the true parameters): what the driver's motors must deliver.

Both models see the command through the same delay: ``sensing.control_delay`` whole
control steps (the command of step k - d is applied in interval k) plus ``plant.delay``
rounded to whole plant steps.  Commands live in a ring buffer ``hist`` (HL, 2) of the
last HL control steps (slot k % HL holds step k); before the first command the driver
holds zero.  Odometry is the true pose plus Gaussian noise drawn from a counter-based
generator keyed by (seed, step, channel), so a run's noise is the same whatever the
batch, chunk or thread; it is refreshed every ``odom_every`` control steps and held
between.

Packed vector ``pp`` (slot names below); energy per wheel is accumulated per plant step:
integral of tau^2 dt [N^2 m^2 s] and of |tau omega_wheel| dt [J].

Reference: DESIGN.md sections 3 ("Dynamic controller", "Plant"); issue 12.
"""
import math

import numpy as np

from diffbot_interception.core._jit import kernel
from diffbot_interception.core.dynamics import (
    dynamic_controller,
    inverse_dynamics,
    perturbation,
    plant_step,
    wheel_speeds,
)
from diffbot_interception.core.skid_lag import skid_velocities
from diffbot_interception.core.spec import PLANT_MODELS
from diffbot_interception.core.transform import wrap_angle
from diffbot_interception.core.velocity_lag import lag_segment, saturate

TORQUE, VELOCITY_LAG, SKID_LAG = 0, 1, 2
ANY_MODEL = -1  #: driver_step_as: the model coded in pp
#: pp: model code, time constants tau_v, tau_w [s], delay [plant steps],
#: saturation v_max [m/s], w_max [rad/s], a_max [m/s^2], alpha_max [rad/s^2] (NaN = none),
#: noise std on x, y [m] and theta [rad], noise seed, odometry every N control steps,
#: control delay [control steps], static gains k_v, k_w [-] (achieved per commanded);
#: skid_lag (core.skid_lag): coupling k_vw [m/rad], k_wv [rad/m], slip gain k_s [-] and time
#: constant tau_s [s], and the slip's state z [-] (the one slot a run writes: zeroed by
#: drive_interval_as at plant step 0, so every run starts from rest)
(P_MODEL, P_TAU_V, P_TAU_W, P_DELAY, P_V_MAX, P_W_MAX, P_A_MAX, P_ALPHA_MAX, P_NOISE_XY,
 P_NOISE_TH, P_SEED, P_ODOM_EVERY, P_CONTROL_DELAY, P_K_V, P_K_W,
 P_K_VW, P_K_WV, P_K_S, P_TAU_S, P_W_S) = range(20)
_M32 = 0xFFFFFFFF


def pack_driver(plant, sensing, dt_plant) -> np.ndarray:
    """``pp`` of ``cfg.plant`` and ``cfg.sensing`` at plant step ``dt_plant`` [s]."""
    pp = np.zeros(20)
    pp[P_MODEL] = PLANT_MODELS.index(plant.model)
    pp[P_TAU_V], pp[P_TAU_W] = plant.tau_v, plant.tau_w
    pp[P_DELAY] = round(plant.delay / dt_plant)
    pp[P_V_MAX], pp[P_W_MAX] = plant.v_max, plant.w_max
    pp[P_A_MAX], pp[P_ALPHA_MAX] = plant.a_max, plant.alpha_max
    pp[P_NOISE_XY], pp[P_NOISE_TH], pp[P_SEED] = sensing.noise_xy, sensing.noise_theta, sensing.seed
    pp[P_ODOM_EVERY], pp[P_CONTROL_DELAY] = sensing.odom_every, sensing.control_delay
    pp[P_K_V], pp[P_K_W] = plant.k_v, plant.k_w
    pp[P_K_VW], pp[P_K_WV] = plant.k_vw, plant.k_wv
    pp[P_K_S], pp[P_TAU_S] = plant.k_slip, plant.tau_slip
    return pp


def history_length(pp, n_sub) -> int:
    """Ring-buffer length HL [control steps] the delays of ``pp`` (k,) or (n, k) need."""
    pp = np.atleast_2d(pp)
    steps = np.ceil(pp[:, P_DELAY] / n_sub) + pp[:, P_CONTROL_DELAY]
    return int(steps.max()) + 2


@kernel
def hash32(x):
    """A 32-bit integer hash (Wellons' lowbias32) of x in [0, 2^32); exact in Python and numba."""
    x = x & _M32
    x ^= x >> 16
    x = (x * 0x7FEB352D) & _M32
    x ^= x >> 15
    x = (x * 0x846CA68B) & _M32
    x ^= x >> 16
    return x


@kernel
def gauss(seed, k, channel):
    """Standard normal draw number (k, channel) of stream ``seed`` (Box-Muller) [-]."""
    h = hash32(hash32(hash32(int(seed)) ^ int(k)) ^ int(channel))
    u1 = (hash32(h ^ 0x5BD1E995) + 0.5) * 2.3283064365386963e-10  # (0, 1)
    u2 = (hash32(h ^ 0x1B873593) + 0.5) * 2.3283064365386963e-10
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@kernel
def sensed_pose(x, y, th, k, pp):
    """Measured pose (x [m], y [m], theta [rad]) at control step k: truth + noise of ``pp``."""
    if pp[P_NOISE_XY] > 0.0:
        x = x + pp[P_NOISE_XY] * gauss(pp[P_SEED], k, 0)
        y = y + pp[P_NOISE_XY] * gauss(pp[P_SEED], k, 1)
    if pp[P_NOISE_TH] > 0.0:
        th = wrap_angle(th + pp[P_NOISE_TH] * gauss(pp[P_SEED], k, 2))
    return x, y, th


@kernel
def delayed_command(hist, g, n_sub, pp):
    """(v, w) the driver applies at global plant step g (n_sub plant steps per control step).

    Step g is delayed by pp[P_DELAY] plant steps, then the command of the control
    interval holding it, pp[P_CONTROL_DELAY] steps older, is read from ``hist``; (0, 0)
    before the first command.
    """
    g = g - int(pp[P_DELAY])
    if g < 0:
        return 0.0, 0.0
    kk = g // n_sub - int(pp[P_CONTROL_DELAY])
    if kk < 0:
        return 0.0, 0.0
    slot = kk % hist.shape[0]
    return hist[slot, 0], hist[slot, 1]


@kernel
def ideal_sensing(pp):
    """True when odometry is the true state at every control step (no noise, no hold)."""
    return pp[P_NOISE_XY] == 0.0 and pp[P_NOISE_TH] == 0.0 and pp[P_ODOM_EVERY] == 1.0


@kernel
def lag_plant_step(x, y, th, v, w, phi_r, phi_l, u_v, u_w, t, dt, rp, qp, pp):
    """velocity_lag: one plant step of the lagged, saturated velocities and kinematics (9).

    The perturbation (30) moves the robot as in :func:`.dynamics.plant_step`; the torque
    disturbance is rejected by the driver's velocity loop.  Returns the new state, (dv,
    dw) applied and the wheel torques (tau_R, tau_L) [N m] the true robot needs.
    """
    dv_p, dw_p, _ = perturbation(t, qp)
    v_new = lag_segment(v, saturate(pp[P_K_V] * u_v, pp[P_V_MAX]), pp[P_TAU_V], pp[P_A_MAX], dt)
    w_new = lag_segment(w, saturate(pp[P_K_W] * u_w, pp[P_W_MAX]), pp[P_TAU_W], pp[P_ALPHA_MAX],
                        dt)
    tau_r, tau_l = inverse_dynamics((v_new - v) / dt, (w_new - w) / dt, v, w, rp)
    v_a, w_a = v + dv_p, w + dw_p
    rate_r, rate_l = wheel_speeds(v, w, rp)
    return (x + v_a * math.cos(th) * dt, y + v_a * math.sin(th) * dt, wrap_angle(th + w_a * dt),
            v_new, w_new, phi_r + rate_r * dt, phi_l + rate_l * dt, dv_p, dw_p, tau_r, tau_l)


@kernel
def skid_plant_step(x, y, th, v, w, phi_r, phi_l, u_v, u_w, t, dt, rp, qp, pp):
    """skid_lag: :func:`lag_plant_step` with the coupling and slip of :mod:`.skid_lag`
    (the slip's state in pp[P_W_S])."""
    dv_p, dw_p, _ = perturbation(t, qp)
    v_new, w_new, pp[P_W_S] = skid_velocities(
        v, w, pp[P_W_S], u_v, u_w, pp[P_K_V], pp[P_K_W], pp[P_K_VW], pp[P_K_WV], pp[P_K_S],
        pp[P_TAU_V], pp[P_TAU_W], pp[P_TAU_S], pp[P_V_MAX], pp[P_W_MAX], pp[P_A_MAX],
        pp[P_ALPHA_MAX], dt)
    tau_r, tau_l = inverse_dynamics((v_new - v) / dt, (w_new - w) / dt, v, w, rp)
    v_a, w_a = v + dv_p, w + dw_p
    rate_r, rate_l = wheel_speeds(v, w, rp)
    return (x + v_a * math.cos(th) * dt, y + v_a * math.sin(th) * dt, wrap_angle(th + w_a * dt),
            v_new, w_new, phi_r + rate_r * dt, phi_l + rate_l * dt, dv_p, dw_p, tau_r, tau_l)


@kernel
def torque_plant_step(x, y, th, v, w, p_r, p_l, u_v, u_w, t, dt, rp_nom, rp_true, dp, qp):
    """torque: the dynamic controller's wheel torques, then one plant step of (8)-(9).

    Returns the plant state, (dv, dw) applied and the wheel torques (tau_R, tau_L) [N m].
    """
    tau_r, tau_l = dynamic_controller(u_v, u_w, v, w, rp_nom, dp)
    x, y, th, v, w, p_r, p_l, dv, dw = plant_step(x, y, th, v, w, p_r, p_l, tau_r, tau_l,
                                                  t, dt, rp_true, qp)
    return x, y, th, v, w, p_r, p_l, dv, dw, tau_r, tau_l


@kernel
def driver_step(x, y, th, v, w, p_r, p_l, u_v, u_w, t, dt, rp_nom, rp_true, dp, qp, pp):
    """One plant step dt [s] of the model coded in pp[P_MODEL] under command (u_v, u_w).

    Returns the plant state, (dv, dw) applied and the wheel torques (tau_R, tau_L) [N m].
    """
    return driver_step_as(ANY_MODEL, x, y, th, v, w, p_r, p_l, u_v, u_w, t, dt, rp_nom, rp_true,
                          dp, qp, pp)


@kernel
def driver_step_as(model, x, y, th, v, w, p_r, p_l, u_v, u_w, t, dt, rp_nom, rp_true, dp, qp, pp):
    """:func:`driver_step` of plant ``model`` (TORQUE, VELOCITY_LAG, SKID_LAG, or ANY_MODEL:
    pp's); a constant ``model`` in a specialised caller compiles only that model."""
    if model == SKID_LAG or (model == ANY_MODEL and pp[P_MODEL] > 1.5):
        return skid_plant_step(x, y, th, v, w, p_r, p_l, u_v, u_w, t, dt, rp_true, qp, pp)
    if model == VELOCITY_LAG or (model == ANY_MODEL and pp[P_MODEL] > 0.5):
        return lag_plant_step(x, y, th, v, w, p_r, p_l, u_v, u_w, t, dt, rp_true, qp, pp)
    return torque_plant_step(x, y, th, v, w, p_r, p_l, u_v, u_w, t, dt, rp_nom, rp_true, dp, qp)


@kernel
def delays(pp):
    """True when ``pp`` delays the command (plant.delay or sensing.control_delay)."""
    return pp[P_DELAY] != 0.0 or pp[P_CONTROL_DELAY] != 0.0


@kernel
def drive_interval(x, y, th, v, w, p_r, p_l, v_c, w_c, hist, g0, count, n_sub, t0_ns, dtp_ns,
                   rp_nom, rp_true, dp, qp, pp):
    """``count`` plant steps from global plant step g0 (scenario time t0_ns [ns]).

    Each step applies (v_c, w_c), or with a delay in ``pp`` :func:`delayed_command` of
    ``hist`` (n_sub plant steps per control step), through :func:`driver_step`.  Returns the plant state (x,
    y, theta, v, w, phi_R,
    phi_L), the first step's (tau_R, tau_L, dv, dw) and the interval's energy per wheel:
    integral of tau^2 dt (R, L) [N^2 m^2 s] and of |tau omega_wheel| dt (R, L) [J].
    """
    return drive_interval_as(ANY_MODEL, delays(pp), True, x, y, th, v, w, p_r, p_l, v_c, w_c,
                             hist, g0, count, n_sub, t0_ns, dtp_ns, rp_nom, rp_true, dp, qp, pp)


@kernel
def drive_interval_as(model, delayed, energy, x, y, th, v, w, p_r, p_l, v_c, w_c, hist, g0,
                      count, n_sub, t0_ns, dtp_ns, rp_nom, rp_true, dp, qp, pp):
    """:func:`drive_interval` of plant ``model`` (:func:`driver_step_as`), reading ``hist``
    only if ``delayed`` (= :func:`delays` of pp) and integrating the energy only if
    ``energy`` (else it is returned as zeros).  Constants in a specialised caller compile
    only what they select: the same operations, so the same results."""
    if count <= 0:
        return x, y, th, v, w, p_r, p_l, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if g0 == 0 and (model == SKID_LAG or (model == ANY_MODEL and pp[P_MODEL] > 1.5)):
        pp[P_W_S] = 0.0  # a run starts from rest
    dt = dtp_ns * 1e-9
    u_v, u_w = v_c, w_c
    if delayed:
        u_v, u_w = delayed_command(hist, g0, n_sub, pp)
    om_r = om_l = 0.0
    if energy:
        om_r, om_l = wheel_speeds(v, w, rp_true)
    x, y, th, v, w, p_r, p_l, dv0, dw0, first_r, first_l = driver_step_as(
        model, x, y, th, v, w, p_r, p_l, u_v, u_w, t0_ns * 1e-9, dt, rp_nom, rp_true, dp, qp, pp)
    e2_r = e2_l = e1_r = e1_l = 0.0
    if energy:
        e2_r, e2_l = first_r * first_r * dt, first_l * first_l * dt
        e1_r, e1_l = abs(first_r * om_r) * dt, abs(first_l * om_l) * dt
    for j in range(1, count):  # the first step apart: inlined, it shares sin/cos(theta)
        if delayed:            # with the error transform of the same sample
            u_v, u_w = delayed_command(hist, g0 + j, n_sub, pp)
        if energy:
            om_r, om_l = wheel_speeds(v, w, rp_true)
        x, y, th, v, w, p_r, p_l, _, _, tau_r, tau_l = driver_step_as(
            model, x, y, th, v, w, p_r, p_l, u_v, u_w, (t0_ns + j * dtp_ns) * 1e-9, dt,
            rp_nom, rp_true, dp, qp, pp)
        if energy:
            e2_r += tau_r * tau_r * dt
            e2_l += tau_l * tau_l * dt
            e1_r += abs(tau_r * om_r) * dt
            e1_l += abs(tau_l * om_l) * dt
    return x, y, th, v, w, p_r, p_l, first_r, first_l, dv0, dw0, e2_r, e2_l, e1_r, e1_l

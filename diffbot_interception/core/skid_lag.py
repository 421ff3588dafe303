"""A skid-steer base's velocity loop: the lag of :mod:`.velocity_lag` with coupling and slip.

A skid-steer base turns by scrubbing its wheels: its yaw rate is (v_R - v_L) / B_eff with an
effective track width B_eff above the real one (Mandow et al. 2007, "Experimental
kinematics for wheeled skid-steer mobile robots"; Clearpath's controllers multiply the
track by ``wheel_separation_multiplier``), and B_eff relaxes as the tyres' scrub builds up
during a turn, so the yaw rate creeps up during a step.  Sides that deliver unequally
couple the channels: turning in place drives it forwards, driving straight turns it.  Per
body channel, with the commands u = (u_v, u_w) delayed by d [s]:

.. math::

    r_v = k_v u_v + k_{vw} u_w, \\qquad r_w = (k_w + k_s z) u_w + k_{wv} u_v

    \\tau_v \\dot v = \\mathrm{sat}(r_v) - v, \\qquad \\tau_w \\dot w = \\mathrm{sat}(r_w) - w,
    \\qquad \\tau_s \\dot z = [\\,|u_w| > W_{TURN}\\,] - z

with the rate limits of :func:`.velocity_lag.lag_segment` on v and w.  k_vw [m/rad] and
k_wv [rad/m] are the coupling; z in [0, 1] is how far the slip has built up: it rises with
time constant tau_s [s] while a turn is commanded (either way) and decays otherwise, and
the yaw gain grows by k_s with it.  A steady turn achieves (k_w + k_s) u_w: the effective
track width is 1 / (k_w + k_s) times the one the driver converts with (Clearpath's
multiplier).  k_vw = k_wv = k_s = 0 is :mod:`.velocity_lag`'s model.

This module is the one implementation of the model: :func:`skid_velocities` is the scalar
kernel the plant steps (core.driver, plant model ``skid_lag``; compiled only for a config
that uses it), :func:`simulate_skid` runs it over recorded commands (what identify fits).

Reference: issue 22 item 2 (models real bases have).
"""
import math

import numpy as np

from diffbot_interception.core._jit import kernel
from diffbot_interception.core.velocity_lag import lag_segment, saturate, simulate_lag

#: [rad/s] a commanded |omega| above this is a turn (the slip builds up)
W_TURN = 0.05


@kernel
def slip_state(z, u_w, tau_s, h):
    """z [-] after h [s] of the held command u_w [rad/s] (module docstring)."""
    target = 1.0 if abs(u_w) > W_TURN else 0.0
    return target - (target - z) * math.exp(-h / tau_s)


@kernel
def skid_velocities(v, w, z, u_v, u_w, k_v, k_w, k_vw, k_wv, k_s, tau_v, tau_w, tau_s,
                    v_max, w_max, a_max, alpha_max, h):
    """(v [m/s], w [rad/s], z [-]) after h [s] of the held, delayed command (u_v [m/s],
    u_w [rad/s]) from (v, w, z) (module docstring; NaN limits: none)."""
    if k_s != 0.0:
        z = slip_state(z, u_w, tau_s, h)
    r_v = saturate(k_v * u_v + k_vw * u_w, v_max)
    r_w = saturate((k_w + k_s * z) * u_w + k_wv * u_v, w_max)
    return lag_segment(v, r_v, tau_v, a_max, h), lag_segment(w, r_w, tau_w, alpha_max, h), z


def slip_column(t, u_w, tau_s) -> np.ndarray:
    """z(t) u_w(t) on the sample times t (n,) of the held command u_w (n,), z from 0."""
    z = np.zeros(len(t))
    for k in range(len(t) - 1):
        z[k + 1] = slip_state(z[k], u_w[k], tau_s, t[k + 1] - t[k])
    return z * u_w


def simulate_skid(t, u_v, u_w, p) -> tuple:
    """(v, w) of the skid model at the sample times t (n,) under held commands (n,).

    ``p``: a mapping with k_v, k_w, k_vw, k_wv, k_s, tau_v, tau_w, tau_s, delay (no
    saturations: the model as identify fits it).  The model is then linear in its gains, so
    each response is a sum of unit lags (:func:`.velocity_lag.simulate_lag`) of the
    commands and of the slip's column :func:`slip_column`.
    """
    t = np.asarray(t, dtype=np.float64)
    u_v, u_w = np.asarray(u_v, dtype=np.float64), np.asarray(u_w, dtype=np.float64)

    def lag(u, tau):
        return simulate_lag(t, u, tau, p['delay'])

    v = lag(p['k_v'] * u_v + p['k_vw'] * u_w, p['tau_v'])
    r_w = p['k_w'] * u_w + p['k_wv'] * u_v
    if p['k_s'] != 0.0:
        r_w = r_w + p['k_s'] * slip_column(t, u_w, p['tau_s'])
    return v, lag(r_w, p['tau_w'])

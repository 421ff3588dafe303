"""Performance measures of a run: ITSE (27), convergence time, peaks, effort, oscillation.

Arrays are batch-free single-run arrays here: ``t`` (steps,), ``err`` (steps, 3) with
columns (x_e [m], y_e [m], theta_e [rad]), ``cmd`` (steps, 2) with (v_c, w_c).
The sample times may be non-uniform (a real robot's bag).

Reference: eq. (27); Table 5; DESIGN.md section 3 ("Cost", "Convergence time").
"""
import math

import numpy as np

from diffbot_interception.core._jit import kernel


@kernel
def itse_term(t, x_e, y_e, th_e, dt):
    """Integrand of J_ITSE (27) over one sample: t |q_e|^2 dt."""
    return t * (x_e * x_e + y_e * y_e + th_e * th_e) * dt


@kernel
def _itse(t, err, t_end):
    total = 0.0
    for k in range(t.shape[0] - 1):
        if t[k] >= t_end:
            break
        total += itse_term(t[k], err[k, 0], err[k, 1], err[k, 2], t[k + 1] - t[k])
    return total


def itse(t, err, t_end=math.inf) -> float:
    """J_ITSE = sum_k t_k |q_e(t_k)|^2 (t_{k+1} - t_k) over t_k < t_end (left rectangles)."""
    return float(_itse(np.ascontiguousarray(t, dtype=np.float64),
                       np.ascontiguousarray(err, dtype=np.float64), float(t_end)))


def convergence_time(t, err, eps, t_stop) -> float:
    """T_c [s]: earliest t after which max(|x_e|, |y_e|, |theta_e|) < eps until t_stop.

    NaN when the error is still outside the band just before t_stop.
    """
    t = np.asarray(t)
    inside = np.max(np.abs(err), axis=1) < eps
    window = t < t_stop
    if not window.any():
        return math.nan
    bad = np.nonzero(window & ~inside)[0]
    if bad.size == 0:
        return float(t[0])
    last = bad[-1]
    if last + 1 >= t.size or not window[last + 1]:
        return math.nan
    return float(t[last + 1])


def peak_errors(t, err, t_start, t_end) -> dict:
    """Peak |x_e|, |y_e|, |theta_e| before, during and after the window [t_start, t_end)."""
    t = np.asarray(t)
    out = {}
    for name, mask in (('before', t < t_start), ('during', (t >= t_start) & (t < t_end)),
                       ('after', t >= t_end)):
        sel = np.abs(err[mask])
        out[name] = {k: (float(sel[:, i].max()) if sel.size else None)
                     for i, k in enumerate(('x_e', 'y_e', 'theta_e'))}
    return out


def control_effort(t, cmd) -> dict:
    """Peak and integral of |v_c| and |w_c|; total variation sum |delta cmd| (oscillation)."""
    t = np.asarray(t)
    dt = np.diff(t)
    a = np.abs(cmd[:-1])
    tv = np.abs(np.diff(cmd, axis=0)).sum(axis=0)
    return {'v_peak': float(np.abs(cmd[:, 0]).max()), 'w_peak': float(np.abs(cmd[:, 1]).max()),
            'v_integral': float((a[:, 0] * dt).sum()), 'w_integral': float((a[:, 1] * dt).sum()),
            'v_total_variation': float(tv[0]), 'w_total_variation': float(tv[1])}


def path_error_stats(t, distance) -> dict:
    """Peak, mean and RMS over the run and the final value of ``distance`` (steps,) [m], the
    distance from the robot to the reference's path (:func:`.path.path_error`)."""
    d = np.asarray(distance, dtype=np.float64)
    if d.size == 0:
        return {'max': None, 'mean': None, 'rms': None, 'final': None}
    return {'max': float(d.max()), 'mean': float(d.mean()), 'rms': float(np.sqrt(np.mean(d * d))),
            'final': float(d[-1])}


def final_stop_time(t, v_r, tol: float = 1e-9) -> float:
    """Time [s] from which the reference speed |v_r| (steps,) [m/s] only falls until the
    end of ``t`` (steps,) [s]: where a path's final slowing to rest begins (t[0] if always)."""
    speed = np.abs(np.asarray(v_r, dtype=np.float64))
    rising = np.flatnonzero(np.diff(speed) > tol)
    return float(t[0] if rising.size == 0 else t[rising[-1] + 1])


def run_metrics(t, err, theta_e_pose, cmd, cfg, guard_activations=0, nonfinite=0,
                energy=None, path_distance=None, stop_time=math.inf) -> dict:
    """One ``metrics.json`` run entry (SI units) computed from the arrays of one run.

    ``energy``: the entry of :func:`wheel_energy` or :func:`energy_of_samples`, or None
    when the run has no torques (written as null).
    ``path_distance`` (steps,) [m], the robot's distance to the path, adds ``path_error``;
    ``stop_time`` [s] is when the reference begins its final stop (a path's,
    :func:`final_stop_time`): T_c counts until then at the latest, since theta_TVR and
    theta_TR aim at a point that comes to rest on the robot and turn singular there.
    """
    p = cfg.perturbation
    horizon = cfg.scenario.duration
    t_stop = min(p.t_start if p.enabled else math.inf, stop_time)
    pose = np.column_stack([err[:, 0], err[:, 1], theta_e_pose])
    return {
        'strategy': cfg.strategy.name, 'controller': cfg.controller.name,
        'perturbed': bool(p.enabled),
        'J_itse_own': itse(t, err, horizon), 'J_itse_pose': itse(t, pose, horizon),
        'T_c': convergence_time(t, err, cfg.metrics.eps_c, t_stop),
        'T_c_pose': convergence_time(t, pose, cfg.metrics.eps_c, t_stop),
        'peak_error': peak_errors(t, err, p.t_start, p.t_end),
        'control_effort': control_effort(t, cmd), 'energy': energy,
        'guard_activations': int(guard_activations), 'nonfinite_commands': int(nonfinite),
        'samples': int(len(t)), 'duration': float(t[-1] - t[0]) if len(t) else 0.0,
        **({} if path_distance is None else {'path_error': path_error_stats(t, path_distance)}),
    }


# ---- the same measures accumulated inside the compiled loop (record=False) ----------------
#: stats[i, slot] of the batch simulator; PEAK + 3 segment + channel: segment 0 before,
#: 1 during, 2 after the window, channel x_e, y_e, theta_e
(S_J_OWN, S_J_POSE, S_GUARDS, S_NONFINITE, S_DIVERGED, S_N_VALID, S_LAST_BAD, S_LAST_BAD_POSE,
 S_LAST_WINDOW, S_PEAK) = range(10)
(S_V_PEAK, S_W_PEAK, S_V_INT, S_W_INT, S_V_TV, S_W_TV, S_E2_R, S_E2_L, S_E1_R,
 S_E1_L) = range(S_PEAK + 9, S_PEAK + 19)
#: path measures (core.path_cost): accumulated (1) or not (0), sum t d^2 dt [m^2 s^2], the foot
#: point's segment and arc length [m], peak and sum of d [m], steps a limit acted on the command,
#: the reference's arc length so far s_r [m] and sum t l^2 dt [m^2 s^2] of the lag l behind it
(S_PATH_ON, S_J_CROSS, S_FOOT, S_S_ROB, S_D_MAX, S_D_SUM, S_SAT, S_S_REF,
 S_J_LAG) = range(S_E1_L + 1, S_E1_L + 10)
#: full-stats path measures (core.path_cost.accumulate_path_stats): the first time [s] the
#: progress deficit was within the end tolerance (-1: not yet), and a histogram of d:
#: N_HIST bins of D_BIN [m] from 0, then one bin for d >= N_HIST * D_BIN (the cap, 1 m)
S_T_GOAL, S_D_HIST = S_J_LAG + 1, S_J_LAG + 2
D_BIN, N_HIST = 1e-3, 1000
N_STATS = S_D_HIST + N_HIST + 1
#: mp: per-run metric parameters: T_c until t_stop [s], window [t_start, t_end) [s], eps_c,
#: J_path's progress weight [-], the end tolerance of time_to_goal [m] (:func:`end_tolerance`)
M_T_STOP, M_T_START, M_T_END, M_EPS, M_PROGRESS, M_GOAL_TOL = range(6)
SEGMENTS, CHANNELS = ('before', 'during', 'after'), ('x_e', 'y_e', 'theta_e')


def pack_metrics(cfg) -> np.ndarray:
    """``mp`` of a config: T_c stops where the perturbation window opens (if enabled)."""
    p = cfg.perturbation
    return np.array([p.t_start if p.enabled else math.inf, p.t_start, p.t_end, cfg.metrics.eps_c,
                     cfg.metrics.progress_weight, end_tolerance(cfg)])


def end_tolerance(cfg) -> float:
    """[m] progress deficit within which the path's end counts as reached (time to goal):
    ``path.goal_tolerance``, or for a path follower at least its own goal checker's
    ``xy_goal_tolerance`` (it stops there)."""
    from diffbot_interception.core.spec import FOLLOWERS
    name, tol = cfg.controller.name, cfg.path.goal_tolerance
    return max(tol, getattr(cfg, name).xy_goal_tolerance) if name in FOLLOWERS else tol


def init_stats(stats) -> None:
    """Start values of stats (n, N_STATS): zero sums, no bad/window sample, no peak (-1)."""
    stats[:, :] = 0.0
    stats[:, S_LAST_BAD:S_LAST_WINDOW + 1] = -1.0
    stats[:, S_PEAK:S_PEAK + 9] = -1.0
    stats[:, S_T_GOAL] = -1.0


@kernel
def accumulate(st, k, n_steps, t, dt, x_e, y_e, th_e, th_p, v_c, w_c, v_prev, w_prev, mp):
    """Add control sample k (time t [s], period dt [s]) to one run's stats row ``st``.

    The same sums as :func:`run_metrics` on the recorded arrays: ITSE over k < n_steps,
    the last sample outside the eps band before t_stop (for T_c), peaks per segment,
    peak / integral (k < n_steps) / total variation (k > 0) of the command.
    """
    accumulate_itse(st, k, n_steps, t, dt, x_e, y_e, th_e, th_p)
    if k < n_steps:
        st[S_V_INT] += abs(v_c) * dt
        st[S_W_INT] += abs(w_c) * dt
    ax, ay, ath, athp = abs(x_e), abs(y_e), abs(th_e), abs(th_p)
    if t < mp[M_T_STOP]:
        st[S_LAST_WINDOW] = k
        if not max(ax, ay, ath) < mp[M_EPS]:
            st[S_LAST_BAD] = k
        if not max(ax, ay, athp) < mp[M_EPS]:
            st[S_LAST_BAD_POSE] = k
    seg = S_PEAK if t < mp[M_T_START] else (S_PEAK + 3 if t < mp[M_T_END] else S_PEAK + 6)
    st[seg] = max(st[seg], ax)
    st[seg + 1] = max(st[seg + 1], ay)
    st[seg + 2] = max(st[seg + 2], ath)
    st[S_V_PEAK] = max(st[S_V_PEAK], abs(v_c))
    st[S_W_PEAK] = max(st[S_W_PEAK], abs(w_c))
    if k > 0:
        st[S_V_TV] += abs(v_c - v_prev)
        st[S_W_TV] += abs(w_c - w_prev)


@kernel
def accumulate_itse(st, k, n_steps, t, dt, x_e, y_e, th_e, th_p):
    """The ITSE sums of :func:`accumulate` alone (J_own, J_pose: what a cost needs)."""
    if k < n_steps:
        st[S_J_OWN] += itse_term(t, x_e, y_e, th_e, dt)
        st[S_J_POSE] += itse_term(t, x_e, y_e, th_p, dt)


def _t_c(last_bad, last_window, dtc_ns) -> float:
    if last_window < 0:
        return math.nan
    if last_bad < 0:
        return 0.0
    if last_bad + 1 > last_window:
        return math.nan
    return (int(last_bad + 1) * dtc_ns) * 1e-9


def _none_if_negative(x):
    return None if x < 0 else float(x)


def wheel_energy(tau2_r, tau2_l, abs_r, abs_l, model='torque') -> dict:
    """The ``energy`` entry of metrics.json from the per-wheel integrals (see results.py)."""
    source = ('motor torques of the dynamic controller' if model == 'torque' else
              'torques the true robot (8) needs for the lagged velocities (inverse dynamics)')
    return {'tau2_R': float(tau2_r), 'tau2_L': float(tau2_l), 'abs_power_R': float(abs_r),
            'abs_power_L': float(abs_l), 'total': float(abs_r + abs_l), 'source': source}


def energy_of_samples(t, torque, wheel_speed, model='torque') -> dict:
    """Energy entry from sampled torques (steps, 2) [N m] and wheel speeds (steps, 2)
    [rad/s] (left rectangles, as a bag's /wheel_states gives them)."""
    dt = np.diff(np.asarray(t))[:, None]
    tau, om = np.asarray(torque)[:-1], np.asarray(wheel_speed)[:-1]
    e2, e1 = (tau * tau * dt).sum(axis=0), np.abs(tau * om * dt).sum(axis=0)
    return wheel_energy(e2[0], e2[1], e1[0], e1[1], model)


def stats_metrics(st, cfg, dtc_ns) -> dict:
    """The :func:`run_metrics` entry of one run from its in-loop stats row ``st``."""
    n = int(st[S_N_VALID])
    peaks = {seg: {ch: _none_if_negative(st[S_PEAK + 3 * i + j]) for j, ch in enumerate(CHANNELS)}
             for i, seg in enumerate(SEGMENTS)}
    return {
        'strategy': cfg.strategy.name, 'controller': cfg.controller.name,
        'perturbed': bool(cfg.perturbation.enabled),
        'J_itse_own': float(st[S_J_OWN]), 'J_itse_pose': float(st[S_J_POSE]),
        'T_c': _t_c(st[S_LAST_BAD], st[S_LAST_WINDOW], dtc_ns),
        'T_c_pose': _t_c(st[S_LAST_BAD_POSE], st[S_LAST_WINDOW], dtc_ns),
        'peak_error': peaks,
        'control_effort': {'v_peak': float(st[S_V_PEAK]), 'w_peak': float(st[S_W_PEAK]),
                           'v_integral': float(st[S_V_INT]), 'w_integral': float(st[S_W_INT]),
                           'v_total_variation': float(st[S_V_TV]),
                           'w_total_variation': float(st[S_W_TV])},
        'energy': wheel_energy(st[S_E2_R], st[S_E2_L], st[S_E1_R], st[S_E1_L], cfg.plant.model),
        'guard_activations': int(st[S_GUARDS]), 'nonfinite_commands': int(st[S_NONFINITE]),
        'samples': n, 'duration': ((n - 1) * dtc_ns) * 1e-9 if n else 0.0,
    }

"""Performance measures of a run: ITSE (27), convergence time, peaks, effort, oscillation.

Arrays are batch-free single-run arrays here: ``t`` (steps,), ``err`` (steps, 3) with
columns (x_e [m], y_e [m], theta_e [rad]), ``cmd`` (steps, 2) with (v_c, w_c).
The sample times may be non-uniform (a real robot's bag).

Reference: eq. (27); Table 5; DESIGN.md section 3 ("Cost", "Convergence time").
"""
import math

import numpy as np

from ._jit import kernel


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
                path_distance=None, stop_time=math.inf) -> dict:
    """One ``metrics.json`` run entry (SI units) computed from the arrays of one run.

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
        'control_effort': control_effort(t, cmd),
        'guard_activations': int(guard_activations), 'nonfinite_commands': int(nonfinite),
        'samples': int(len(t)), 'duration': float(t[-1] - t[0]) if len(t) else 0.0,
        **({} if path_distance is None else {'path_error': path_error_stats(t, path_distance)}),
    }

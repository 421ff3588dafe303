"""Turn a bag (ours or a real robot's) into the paper's metrics and Figures 6-9.

Needs ``/odom`` and ``/reference`` (nav_msgs/Odometry); uses our ``/tracking_error``,
``/cmd_vel`` and ``/wheel_states`` when present.  The sample times are the odom
stamps; the reference is advanced to each odom stamp along its own twist, as the
error-transform node does; commands are held between their samples.  Errors missing
from the bag are computed with the core's error transform for the config's strategy.
"""
from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from .. import cdr
from ..bag import msgdefs
from ..bag.reader import deserialize, iter_raw
from ..core.controllers import control, pack_controller
from ..core.metrics import run_metrics
from ..core.timebase import ns, scenario_start_ns, seconds
from ..core.trajectories import pack_trajectory, unicycle_arc
from ..core.transform import pack_strategy, tracking_error, wrap_angle
from ..messages import pose_twist, posture, stamp_ns, twist_of

TOPICS = ('/odom', '/reference', '/tracking_error', '/cmd_vel', '/wheel_states')


def _row(topic, msg, log_ns):
    """(stamp [ns], values) of one message of a known topic."""
    header = getattr(msg, 'header', None)
    t_ns = stamp_ns(header.stamp) if header is not None else log_ns
    if topic in ('/odom', '/reference'):
        return t_ns, pose_twist(msg)
    if topic == '/tracking_error':
        return t_ns, posture(msg)
    if topic == '/cmd_vel':
        return t_ns, twist_of(msg)
    return t_ns, tuple(msg.effort[:2]) if len(msg.effort) >= 2 else (math.nan, math.nan)


def read_series(bag) -> dict:
    """``{topic: (stamps (n,) int64, values (n, k))}``, one sample per stamp (first kept)."""
    rows = {t: {} for t in TOPICS}
    views = {}  # cdr views: a tenth of rclpy's deserialization (whole seconds on a long bag)
    for raw in iter_raw(bag, TOPICS):
        if raw.type not in views:
            views[raw.type] = cdr.decoder(msgdefs.message_class(raw.type)) \
                if raw.type in cdr.DECODERS else functools.partial(deserialize, raw.type)
        t_ns, values = _row(raw.topic, views[raw.type](raw.data), raw.log_time_ns)
        rows[raw.topic].setdefault(t_ns, values)
    out = {}
    for topic, by_stamp in rows.items():
        stamps = np.array(sorted(by_stamp), dtype=np.int64)
        out[topic] = (stamps, np.array([by_stamp[s] for s in stamps], dtype=float))
    return out


def _hold(stamps, values, at, width):
    """Latest sample at or before each time of ``at`` (zeros before the first)."""
    if len(stamps) == 0:
        return np.zeros((len(at), width))
    idx = np.searchsorted(stamps, at, side='right') - 1
    out = values[np.clip(idx, 0, None)].copy()
    out[idx < 0] = 0.0
    return out


def align(series, cfg) -> dict:
    """Arrays on the odom time base: t, pose, ref, err, theta_e_pose, cmd, torque."""
    odom_t, odom = series['/odom']
    ref_t, ref = series['/reference']
    if len(odom_t) == 0 or len(ref_t) == 0:
        raise ValueError('the bag needs /odom and /reference messages')
    t0 = scenario_start_ns(cfg.ros, int(ref_t[0]))  # a node started alone: its first stamp
    end = t0 + ns(cfg.scenario.duration)
    err_t, err = series['/tracking_error']
    first = max(t0, ref_t[0], err_t[0] if len(err_t) else 0)  # samples the graph acted on
    keep = (odom_t >= first) & (odom_t <= end)
    at, pose = odom_t[keep], odom[keep]
    if len(at) == 0:
        raise ValueError('no /odom sample inside the scenario window')
    idx = np.searchsorted(ref_t, at, side='right') - 1
    refs = np.array([unicycle_arc(*ref[i, :3], ref[i, 3], ref[i, 4], seconds(a - ref_t[i]))
                     + (ref[i, 3], ref[i, 4]) for i, a in zip(idx, at)])
    t = seconds(at - t0)
    if len(err_t):
        err = _hold(err_t, err, at, 3)
    else:
        sp, tp = pack_strategy(cfg.strategy), pack_trajectory(cfg.scenario)
        err = np.array([tracking_error(sp, tp, tk, *p[:3], *r[:4])[:3]
                        for tk, p, r in zip(t, pose, refs)])
    th_pose = np.array([wrap_angle(r[2] - p[2]) for p, r in zip(pose, refs)])
    cmd_t, cmd = series['/cmd_vel']
    torque_t, torque = series['/wheel_states']
    warnings = []
    late = seconds(first - t0)
    if late > 2 * cfg.scenario.dt_control:
        warnings.append(f'the bag starts {late:.3f} s after scenario t = 0 (first /odom, '
                        f'/reference or /tracking_error): J and T_c cover only what was recorded')
    return dict(warnings=warnings, t=t, pose=pose[:, :3], ref=refs, err=err, theta_e_pose=th_pose,
                cmd=_hold(cmd_t, cmd, at, 2),
                torque=_hold(torque_t, torque, at, 2) if len(torque_t) else None)


def guard_count(a, cfg) -> int:
    """Singularity-guard activations of the config's law on the recorded errors."""
    cp = pack_controller(cfg)
    return int(sum(control(t, *e, r[3], r[4], cp)[2] for t, e, r in
                   zip(a['t'][:-1], a['err'][:-1], a['ref'][:-1])))


def report_bag(bag, cfg, out_dir, source='report', figures=True) -> list[dict]:
    """Write ``metrics.json`` and the figures for one bag; return the run entries."""
    from ..plots import RunSeries, write_figures
    from .results import write_metrics
    a = align(read_series(bag), cfg)
    run = run_metrics(a['t'], a['err'], a['theta_e_pose'], a['cmd'], cfg, guard_count(a, cfg))
    run.update(source=source, bag=str(bag), mode=cfg.ros.mode, warnings=a['warnings'])
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_metrics(out_dir / 'metrics.json', [run])
    if figures:
        label = f'{cfg.strategy.name} + {cfg.controller.name}'
        series = RunSeries(label, a['t'], a['pose'], a['ref'][:, :3], a['err'], a['cmd'], a['torque'])
        p = cfg.perturbation
        write_figures([series], out_dir / 'figures',
                      (p.t_start, p.t_end) if p.enabled else None, title=f'{label} ({source})')
    return [run]

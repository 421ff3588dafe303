"""Turn a bag (ours or a real robot's) into the paper's metrics and Figures 6-9.

Needs ``/odom`` and ``/reference`` (nav_msgs/Odometry); uses our ``/tracking_error``,
``/cmd_vel`` and ``/wheel_states`` when present.  The sample times are the odom
stamps; the reference is advanced to each odom stamp along its own twist, as the
error-transform node does; commands are held between their samples.  Errors missing
from the bag are computed with the core's error transform for the config's strategy
(the future from the recorded /reference_plan, else along the tangent).  The path error
is the distance to the recorded /reference_path in force at each sample (to the
reference's own positions without one); a path's ``goal`` comes from the plan.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from diffbot_interception.core.controllers import control, pack_controller
from diffbot_interception.core.metrics import energy_of_samples, final_stop_time, run_metrics
from diffbot_interception.core.paths.timed import path_error
from diffbot_interception.core.spec import FOLLOWERS
from diffbot_interception.core.timebase import ns, scenario_start_ns, seconds
from diffbot_interception.core.trajectories import PATH_START, goal_step, reference_end, unicycle_arc
from diffbot_interception.core.transform import PREDICTION, TANGENT, pack_strategy, tracking_error, wrap_angle
from diffbot_interception.tools.simulation import goal_entry
from diffbot_interception.wire.bag_messages import iter_decoded
from diffbot_interception.wire.messages import path_points, plan_of, pose_twist, posture, stamp_ns, twist_of

TOPICS = ('/odom', '/reference', '/tracking_error', '/cmd_vel', '/wheel_states')
#: latched: the reference's path (figures, path error) and plan (future, end of a path)
PLAN_TOPICS = ('/reference_path', '/reference_plan')
LATE_COMMAND = 0.25  # [s] realtime: a first command later than this after t = 0 is warned of
LATE_START = 0.1  # [s] a bag whose first samples come later than this (or 3 control periods) is warned of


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
    effort = tuple(msg.effort[:2]) if len(msg.effort) >= 2 else (math.nan, math.nan)
    speed = tuple(msg.velocity[:2]) if len(msg.velocity) >= 2 else (math.nan, math.nan)
    return t_ns, effort + speed  # torques [N m], wheel speeds [rad/s]


def read_series(bag, topics=None) -> dict:
    """``{topic: (stamps (n,) int64, values (n, k))}``, one sample per stamp (first kept);
    ``paths``: [(valid from [ns], xy (k, 2))] of /reference_path, ``plans``: [(tp, epoch [ns])]
    of /reference_plan, in the order they came.

    ``topics``: ``{name in TOPICS or PLAN_TOPICS: name in the bag}`` for a remapped or
    namespaced graph.
    """
    names = {t: (topics or {}).get(t, t) for t in TOPICS + PLAN_TOPICS}
    ours = {actual: t for t, actual in names.items()}
    taken = {t: [] for t in TOPICS + PLAN_TOPICS}  # (log time [ns], what the message gave)
    for item in iter_decoded(bag, list(ours), log_time_order=False):
        topic = ours[item.topic]
        taken[topic].append((item.log_time_ns, _taken(topic, item.msg, item.log_time_ns)))
    for items in taken.values():  # each topic in log-time order (ties: file order), stable
        items.sort(key=lambda item: item[0])
    out = {'paths': [p for _, p in taken['/reference_path'] if p is not None],
           'plans': [p for _, p in taken['/reference_plan'] if p is not None]}
    for topic in TOPICS:
        by_stamp = {}
        for _, (t_ns, values) in taken[topic]:
            by_stamp.setdefault(t_ns, values)
        stamps = np.array(sorted(by_stamp), dtype=np.int64)
        out[topic] = (stamps, np.array([by_stamp[s] for s in stamps], dtype=float))
    return out


def _taken(topic, msg, log_ns):
    """What :func:`read_series` keeps of one message: (valid from [ns], xy) of a path with
    poses, the plan of a plan message (None: none), else the :func:`_row`.

    The bag is read in file order and each topic put in log-time order after (what a
    log-time-order read gives each topic): merging the topics in log-time order (mcap's
    heap, in Python) cost about a sixth of the read's CPU.
    """
    if topic == '/reference_path':
        return (stamp_ns(msg.poses[0].header.stamp), path_points(msg)) if msg.poses else None
    if topic == '/reference_plan':
        return plan_of(msg)
    return _row(topic, msg, log_ns)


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
    plan = series['plans'][-1] if series['plans'] else None
    if len(err_t):
        err = _hold(err_t, err, at, 3)
    else:  # the future from the recorded plan, as the node would have had it
        sp, (tp, epoch) = pack_strategy(cfg.strategy), plan or (np.zeros(PATH_START), t0)
        sp[PREDICTION] = sp[PREDICTION] if plan is not None else TANGENT
        err = np.array([tracking_error(sp, tp, seconds(a - epoch), *p[:3], *r[:4])[:3]
                        for a, p, r in zip(at, pose, refs)])
    th_pose = np.array([wrap_angle(r[2] - p[2]) for p, r in zip(pose, refs)])
    cmd_t, cmd = series['/cmd_vel']
    torque_t, torque = series['/wheel_states']
    warnings = []
    late = seconds(first - t0)
    # the chain's first answer comes a sample or two after t = 0 (the reference's first
    # message, the next odometry, the error transform): 22 ms on a 100 Hz deploy is not late
    if late > max(3 * cfg.scenario.dt_control, LATE_START):
        warnings.append(f'the bag starts {late:.3f} s after scenario t = 0 (first /odom, '
                        f'/reference or /tracking_error): J and T_c cover only what was recorded')
    moving = (cmd_t >= t0) & np.any(cmd != 0.0, axis=1) if len(cmd_t) else np.zeros(0, bool)
    waited = seconds(cmd_t[moving][0] - t0) if moving.any() else 0.0
    on_clock = cfg.scenario.lag_slow == 0.0  # time scaling makes the reference wait
    if cfg.ros.mode == 'realtime' and on_clock and waited > max(LATE_COMMAND, 5 * cfg.scenario.dt_control):
        warnings.append(f'the first command came {waited:.3f} s after scenario t = 0: the reference '
                        f'ran on without the robot (the nodes took longer to start and discover '
                        f'each other than the startup delay; raise bringup --startup-delay, or '
                        f'let the reference wait: scenario.lag_slow)')
    early = (end - at[-1]) * 1e-9
    goal = None if plan is None else goal_step(reference_end(plan[0]), seconds(at - plan[1]),
                                               pose[:, :2], cfg.path.goal_tolerance)
    if early > max(2 * cfg.scenario.dt_control, 0.01 * cfg.scenario.duration) and goal is None:
        warnings.append(f'the bag ends {early:.3f} s before the scenario end (last /odom; a full '
                        f'disk or a stopped recorder?): J and T_c cover only what was recorded')
    return dict(warnings=warnings, t=t, at=at, plan=plan, paths=series['paths'],
                pose=pose[:, :3], ref=refs, err=err, theta_e_pose=th_pose,
                cmd=_hold(cmd_t, cmd, at, 2),
                torque=_hold(torque_t, torque[:, :2], at, 2) if len(torque_t) else None,
                wheel_speed=_hold(torque_t, torque[:, 2:], at, 2) if len(torque_t) else None)


def guard_count(a, cfg) -> int:
    """Singularity-guard activations of the config's law on the recorded errors (a path
    follower has no guard: 0)."""
    if cfg.controller.name in FOLLOWERS:
        return 0
    cp = pack_controller(cfg)
    return int(sum(control(t, *e, r[3], r[4], cp)[2] for t, e, r in
                   zip(a['t'][:-1], a['err'][:-1], a['ref'][:-1])))


def path_distance(a) -> tuple:
    """(distance (steps,) [m] from each robot sample to the reference's path in force then,
    the path (k, 2) as drawn: the recorded /reference_paths, NaN rows between replans).
    Without a /reference_path (another node's /reference): the reference's own positions."""
    pose, at = a['pose'][:, :2], a['at']
    if not a['paths']:
        return path_error(a['ref'][:, :2], pose), a['ref'][:, :2]
    starts = np.array([p[0] for p in a['paths']], dtype=np.int64)
    which = np.clip(np.searchsorted(starts, at, side='right') - 1, 0, None)
    distance = np.empty(len(at))
    for i, (_, xy) in enumerate(a['paths']):
        sel = which == i
        if sel.any():
            distance[sel] = path_error(xy, pose[sel])
    gap = np.full((1, 2), np.nan)
    return distance, np.concatenate([np.concatenate((xy, gap)) for _, xy in a['paths']])[:-1]


def report_bag(bag, cfg, out_dir, source='report', figures=True, topics=None) -> list[dict]:
    """Write ``metrics.json`` and the figures for one bag; return the run entries.

    ``topics`` as for :func:`read_series`.
    """
    from diffbot_interception.plots import RunSeries, write_figures
    from diffbot_interception.tools.results import write_metrics
    a = align(read_series(bag, topics), cfg)
    energy = None
    if a['torque'] is not None and np.isfinite(a['torque']).all() and np.isfinite(a['wheel_speed']).all():
        energy = energy_of_samples(a['t'], a['torque'], a['wheel_speed'], cfg.plant.model)
    distance, polyline = path_distance(a)
    end = reference_end(a['plan'][0]) if a['plan'] is not None else None
    run = run_metrics(a['t'], a['err'], a['theta_e_pose'], a['cmd'], cfg, guard_count(a, cfg),
                      energy=energy, path_distance=distance, stop_time=math.inf if end is None else
                      final_stop_time(a['t'], a['ref'][:, 3]))
    run.update(source=source, bag=str(bag), mode=cfg.ros.mode, warnings=a['warnings'])
    if end is not None:
        t_plan = seconds(a['at'] - a['plan'][1])
        reached = goal_step(end, t_plan, a['pose'][:, :2], cfg.path.goal_tolerance) is not None
        run['goal'] = goal_entry(end, a['t'][-1], a['pose'][-1, :2], reached)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_metrics(out_dir / 'metrics.json', [run])
    if figures:
        label = f'{cfg.strategy.name} + {cfg.controller.name}'
        series = RunSeries(label, a['t'], a['pose'], a['ref'][:, :3], a['err'], a['cmd'], a['torque'],
                           path=polyline if end is not None else None)
        p = cfg.perturbation
        write_figures([series], out_dir / 'figures', (p.t_start, p.t_end) if p.enabled else None,
                      title=f'{label} ({source})', jobs=2)
    return [run]

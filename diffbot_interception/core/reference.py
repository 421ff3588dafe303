"""The reference a run follows, as one packed vector ``tp``: built-in curve or timed path, anchored.

One builder for every room: the batch simulator, the reference node (from ``path.file``, or
from the poses of a nav_msgs/Path) and the tools call :func:`build_reference`, so the same
inputs give a bit-identical ``tp`` everywhere (the lockstep graph equals the simulator).

``scenario.anchor: robot`` lays the reference out relative to the robot: its start pose
(the built-in curve's (ref_x0, ref_y0, ref_theta0) or the path's first sample) is moved onto
the robot's pose, the shape turned with the robot's heading.  Offline and in lockstep the
robot's pose is the scenario's initial one (x0, y0, theta0); in realtime the reference node
takes it from /odom.  A path received on ``path.topic`` is in ``ros.odom_frame`` already and is
never anchored.

Reference: DESIGN.md section 4; issue 11 and issue 10 item 4.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from diffbot_interception.core.paths.timed import PathError, TimedPath, build_timed_path, read_waypoints, replan
from diffbot_interception.core.trajectories import anchor_motion, pack_trajectory, reference_state, rigid_motion


@dataclass(frozen=True, eq=False)
class Reference:
    """``tp`` (k,) for :func:`.trajectories.reference_state`; ``timed`` the path (None for a
    built-in curve), ``anchor`` the rigid motion applied (None: none), ``warnings`` one line
    per thing done to the path's input."""

    tp: np.ndarray
    timed: TimedPath | None = None
    anchor: tuple | None = None
    warnings: tuple = ()


def robot_start(cfg) -> tuple:
    """The scenario's initial robot pose (x0 [m], y0 [m], theta0 [rad])."""
    sc = cfg.scenario
    return sc.x0, sc.y0, sc.theta0


def offline_anchor(cfg):
    """The robot pose the reference is anchored to offline and in lockstep (None: world)."""
    return robot_start(cfg) if cfg.scenario.anchor == 'robot' else None


def path_points(cfg) -> np.ndarray:
    """The waypoints (n, 2) or (n, 3) of ``path.file``; PathError naming the file or the key."""
    _require_file(cfg)
    return read_waypoints(cfg.path.file)


def _require_file(cfg) -> None:
    if not cfg.path.file:
        raise PathError("scenario.trajectory 'path' needs 'path.file' here (a path on "
                        f"'path.topic' ({cfg.path.topic}) exists only in a running ROS graph)")


def path_limits(cfg) -> dict:
    """build_timed_path's keyword arguments from ``cfg``: speed, limits, dt = dt_control."""
    p = cfg.path
    yaw = math.inf if math.isnan(p.max_yaw_rate) else p.max_yaw_rate
    return dict(v_d=cfg.scenario.v_d, max_lateral_accel=p.max_lateral_accel,
                max_accel=p.max_accel, dt=cfg.scenario.dt_control, max_yaw_rate=yaw)


def build_reference(cfg, points=None, anchor_pose=None, t0: float = 0.0) -> Reference:
    """The reference of ``cfg``: a built-in curve, or the path through ``points`` (default:
    ``path.file``) timed from ``t0`` [s]; moved onto ``anchor_pose`` (x, y, theta) if given.

    Raises PathError (a ValueError) for a path that cannot be read or timed.
    """
    sc = cfg.scenario
    if sc.trajectory != 'path':
        tp = pack_trajectory(sc)
        if anchor_pose is None:
            return Reference(tp)
        motion = anchor_motion(reference_state(tp, 0.0)[:3], anchor_pose)
        return Reference(pack_trajectory(sc, anchor=motion), anchor=motion)
    if points is None and t0 == 0.0:
        return _file_reference(cfg, anchor_pose)
    timed = build_timed_path(points if points is not None else path_points(cfg), t0=t0,
                             **path_limits(cfg))
    return _path_reference(sc, timed, anchor_pose)


def _path_reference(scenario, timed: TimedPath, anchor_pose) -> Reference:
    motion = None
    if anchor_pose is not None:
        motion = anchor_motion((timed.x[0], timed.y[0], timed.theta[0]), anchor_pose)
    return Reference(pack_trajectory(scenario, timed, motion), timed, motion, timed.warnings)


def replan_reference(cfg, old: Reference, points, t_now: float, robot_xy=None) -> Reference:
    """The reference after a new path ``points`` arrives at ``t_now`` [s] (:func:`.path.replan`:
    entered nearest ``robot_xy``, no jump in speed); the first path if ``old`` has none."""
    if old is None or old.timed is None:
        return build_reference(cfg, points, t0=t_now)
    timed = replan(old.timed, points, t_now, robot_xy)
    return _path_reference(cfg.scenario, timed, None)


def _file_key(cfg):
    """What the timed path of ``path.file`` depends on: file identity and the limits."""
    try:
        st = Path(cfg.path.file).expanduser().stat()
        stamp = (st.st_mtime_ns, st.st_size)
    except OSError:
        stamp = None  # read_waypoints names the problem
    return cfg.path.file, stamp, tuple(sorted(path_limits(cfg).items()))


def _file_reference(cfg, anchor_pose) -> Reference:
    _require_file(cfg)
    file, stamp, limits = _file_key(cfg)
    if stamp is None:  # unreadable: read_waypoints raises, naming the file
        timed = build_timed_path(read_waypoints(file), **dict(limits))
    else:
        timed = _timed_file(file, stamp, limits)
    return _path_reference(cfg.scenario, timed, anchor_pose)


@functools.lru_cache(maxsize=8)
def _timed_file(file, stamp, limits) -> TimedPath:
    """The timed path of one version of a file (PSO simulates one path many times; a
    TimedPath is immutable, so sharing it is safe)."""
    return build_timed_path(read_waypoints(file), **dict(limits))


def reference_polyline(ref: Reference, t) -> np.ndarray:
    """The reference's path in the plane (k, 2) [m]: a timed path's dense curve (anchored
    like the reference), else the reference's positions at the times ``t`` (steps,) [s]."""
    if ref.timed is not None:
        xy = np.array(ref.timed.curve, dtype=np.float64)
        if ref.anchor is not None:
            xy = np.array([rigid_motion(*ref.anchor, x, y) for x, y in xy])
        return xy
    return np.array([reference_state(ref.tp, float(tk))[:2] for tk in np.asarray(t)])


def path_samples(ref: Reference, duration: float, max_points: int = 20000,
                 curve_points: int = 400) -> tuple:
    """The reference's path as poses for a nav_msgs/Path: (t (k,) [s], xy (k, 2) [m], theta (k,)
    [rad]), t when the reference passes each pose.

    A path: :func:`reference_polyline` (the polyline the path error is measured to), every
    j-th point if longer than ``max_points``; a built-in curve: ``curve_points`` + 1 poses
    evenly spread in time over [0, ``duration``].
    """
    if ref.timed is None:
        t = np.linspace(0.0, duration, curve_points + 1)
        xy = reference_polyline(ref, t)
    else:
        xy = reference_polyline(ref, None)
        step = -(-xy.shape[0] // max_points)
        if step > 1:
            xy = np.concatenate((xy[:-1:step], xy[-1:]))
        s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))
        t = np.interp(s * (ref.timed.s[-1] / s[-1] if s[-1] > 0 else 1.0), ref.timed.s, ref.timed.t)
    theta = np.array([reference_state(ref.tp, float(tk))[2] for tk in t])
    return t, xy, theta


#: [m] waypoints of the path timed once at start to load the path kernels
WARM_UP = ((0.0, 0.0), (0.5, 0.0), (1.0, 0.2))


def load_path_kernels(cfg) -> None:
    """Compile (or load) the kernels of a path reference now (one path timed and evaluated,
    then replanned as a preempting plan is), not when the first plan or the first preemption
    comes (a standing reference node: compiling the replan at the first preemption blocked
    the reference node 2 s in the standing soak, and the reference left the robot 1.15 m
    behind)."""
    first = replan_reference(cfg, None, WARM_UP, 0.0)
    reference_state(first.tp, 0.5)
    reference_state(replan_reference(cfg, first, WARM_UP[1:], 0.5, WARM_UP[1]).tp, 0.7)

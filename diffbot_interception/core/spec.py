"""The one table of every parameter: name, type, unit, default, range, meaning.

The loader (:mod:`.params`), the ROS nodes' parameter descriptors and the README's
parameter table are all generated from :data:`SPECS`; a test checks the README
against it.  Defaults are the paper's (Tables 1-2, section 4) where the paper gives
one, and DESIGN.md's choices where it is silent.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

NAN = float('nan')


@dataclass(frozen=True)
class ParamSpec:
    """One parameter. ``kind`` is one of float, int, bool, str, float_array.

    ``runtime``: the nodes accept a change while running (validated by the same range,
    applied at the next sample); every other parameter is read-only once a node runs.
    """

    name: str
    kind: str
    default: Any
    unit: str
    description: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] | None = None
    allow_nan: bool = False
    length: int | None = None
    #: may change while the node runs (rclpy's parameter services); else read-only
    runtime: bool = False

    @property
    def section(self) -> str:
        return self.name.split('.', 1)[0]

    def range_text(self) -> str:
        """Human-readable allowed range, used in errors and in the README."""
        if self.choices:
            return ' | '.join(self.choices)
        if self.kind == 'bool':
            return 'true | false'
        lo = '-inf' if self.lo is None else f'{self.lo:g}'
        hi = 'inf' if self.hi is None else f'{self.hi:g}'
        text = f'[{lo}, {hi}]'
        if self.length:
            text = f'{self.length} values in {text}'
        if self.allow_nan:
            text += ' or NaN (none)'
        return text


def _f(name, default, unit, desc, lo=None, hi=None, allow_nan=False, runtime=False):
    return ParamSpec(name, 'float', default, unit, desc, lo, hi, allow_nan=allow_nan,
                     runtime=runtime)


def _s(name, default, choices, desc):
    return ParamSpec(name, 'str', default, '-', desc, choices=tuple(choices))


def _g(name, default, desc):
    return ParamSpec(name, 'float_array', list(default), '-', desc, 0.0, 1e6, length=2, runtime=True)


def _follower_specs(section: str, table) -> tuple:
    """``<section>.<Nav2 name>`` rows from a follower's parameter table (core.followers)."""
    kinds = {'float': 'float', 'int': 'int', 'bool': 'bool'}
    out = []
    for p in table:
        default = bool(p.default) if p.kind == 'bool' else (int(p.default) if p.kind == 'int' else float(p.default))
        lo = None if p.kind == 'bool' or p.lo == -math.inf else p.lo
        hi = None if p.kind == 'bool' or p.hi == math.inf else p.hi
        out.append(ParamSpec(f'{section}.{p.name}', kinds[p.kind], default, p.unit,
                             f'{p.description} (Nav2 {section})', lo, hi))
    return tuple(out)


def _followers() -> tuple:
    from diffbot_interception.core.followers.mppi_params import TABLE as MPPI_TABLE
    from diffbot_interception.core.followers.tables import GRACEFUL_TABLE, RPP_TABLE
    return (_follower_specs('rpp', RPP_TABLE) + _follower_specs('graceful', GRACEFUL_TABLE)
            + _follower_specs('mppi', MPPI_TABLE))


STRATEGIES = ('reference', 'line_of_sight', 'interception')
#: the trajectory-tracking laws (they see the tracking error; the strategies apply to them)
TRACKING_LAWS = ('fosmc', 'hptc', 'kanayama')
#: the path followers of Nav2 (issue 24; they see the pose and the path, no strategy)
FOLLOWERS = ('rpp', 'graceful', 'mppi')
CONTROLLERS = TRACKING_LAWS + FOLLOWERS
TRAJECTORIES = ('circle', 'line', 'figure_eight', 'path')
PLANT_MODELS = ('torque', 'velocity_lag', 'skid_lag')
ANCHORS = ('world', 'robot')

SPECS: tuple[ParamSpec, ...] = (
    # Table 1 and section 4: d = 0, I_w = 0 (nominal model, used by the dynamic controller)
    _f('robot.L', 0.15, 'm', 'half of the track width (Table 1)', 1e-3, 10.0),
    _f('robot.R', 0.03, 'm', 'wheel radius (Table 1)', 1e-3, 10.0),
    _f('robot.m', 4.5, 'kg', 'total mass (Table 1)', 1e-3, 1e4),
    _f('robot.I', 3.0, 'kg m^2', 'total moment of inertia (Table 1)', 1e-6, 1e4),
    _f('robot.d', 0.0, 'm', 'centre of mass ahead of the wheel axle (section 4: 0)', -10.0, 10.0),
    _f('robot.I_w', 0.0, 'kg m^2', 'moment of inertia of each wheel (section 4: 0)', 0.0, 1e3),
    _f('robot.m_c', 4.5, 'kg', 'mass without wheels and actuators', 0.0, 1e4),
    # true plant = nominal robot scaled (model mismatch)
    _f('plant.mass_scale', 1.0, '-', 'true m and m_c = nominal times this', 0.01, 100.0),
    _f('plant.inertia_scale', 1.0, '-', 'true I and I_w = nominal times this', 0.01, 100.0),
    # the driver: torque (dynamic controller + (8)) or a first-order velocity loop
    _s('plant.model', 'torque', PLANT_MODELS,
       'torque: dynamic controller + model (8); velocity_lag: tau dy/dt = sat(k u(t - delay)) - y per channel; '
       'skid_lag: velocity_lag with the coupling k_vw, k_wv and the slip k_slip, tau_slip (core/skid_lag.py)'),
    _f('plant.tau_v', 0.05, 's', 'velocity_lag: time constant of v (0: none)', 0.0, 10.0),
    _f('plant.tau_w', 0.05, 's', 'velocity_lag: time constant of w (0: none)', 0.0, 10.0),
    _f('plant.k_v', 1.0, '-', 'velocity_lag: static gain of v (achieved per commanded v)', 0.02, 50.0),
    _f('plant.k_w', 1.0, '-', 'velocity_lag: static gain of w (achieved per commanded w)', 0.02, 50.0),
    _f('plant.k_vw', 0.0, 'm/rad', 'skid_lag: v achieved per commanded w (coupling)', -50.0, 50.0),
    _f('plant.k_wv', 0.0, 'rad/m', 'skid_lag: w achieved per commanded v (coupling)', -50.0, 50.0),
    _f('plant.k_slip', 0.0, '-', 'skid_lag: gain of the slow part of w (slip: a steady turn '
       'achieves k_w + k_slip)', -50.0, 50.0),
    _f('plant.tau_slip', 0.5, 's', 'skid_lag: time constant of the slow part of w', 1e-3, 100.0),
    _f('plant.delay', 0.0, 's', 'pure delay of the command in the driver (both models), whole dt_plant steps',
       0.0, 1.0),
    _f('plant.v_max', NAN, 'm/s', 'velocity_lag: saturation of v', 0.0, 1e6, True),
    _f('plant.w_max', NAN, 'rad/s', 'velocity_lag: saturation of w', 0.0, 1e6, True),
    _f('plant.a_max', NAN, 'm/s^2', 'velocity_lag: limit on |dv/dt|', 0.0, 1e9, True),
    _f('plant.alpha_max', NAN, 'rad/s^2', 'velocity_lag: limit on |dw/dt|', 0.0, 1e9, True),
    # sensing and timing of the loop (all off by default)
    _f('sensing.noise_xy', 0.0, 'm', 'odometry noise: standard deviation on x and on y', 0.0, 10.0),
    _f('sensing.noise_theta', 0.0, 'rad', 'odometry noise: standard deviation on theta', 0.0, 3.0),
    ParamSpec('sensing.seed', 'int', 0, '-', 'seed of the odometry noise (per run)', 0, 2**31 - 1),
    ParamSpec('sensing.odom_every', 'int', 1, '-',
              'odometry refreshed every this many control steps, held between', 1, 10000),
    ParamSpec('sensing.control_delay', 'int', 0, '-',
              'the driver applies the command of this many control steps ago', 0, 1000),
    # reference trajectory, eq. (29) as DESIGN.md section 3 reads it
    _s('scenario.trajectory', 'circle', TRAJECTORIES,
       'reference trajectory (path: a nav_msgs/Path on path.topic, or path.file)'),
    _s('scenario.anchor', 'world', ANCHORS,
       'robot: the reference (curve or path.file) starts at the robot\'s pose, turned with its '
       'heading (lockstep: scenario.x0/y0/theta0; realtime: the /odom pose at t = 0)'),
    _f('scenario.v_d', 4.0, 'm/s', 'reference linear speed (eq. 29); path: cruise speed (not 0; '
       'negative drives it backwards)', -50.0, 50.0),
    _f('scenario.w_d', 1.0, 'rad/s', 'reference angular speed (eq. 29); figure-eight: base frequency', -50.0, 50.0),
    _f('scenario.ref_x0', 4.0, 'm', 'reference initial x', -1e4, 1e4),
    _f('scenario.ref_y0', 0.0, 'm', 'reference initial y', -1e4, 1e4),
    _f('scenario.ref_theta0', math.pi / 2, 'rad', 'reference initial heading', -10.0, 10.0),
    _f('scenario.eight_size', 4.0, 'm', 'figure-eight half width', 0.01, 1e3),
    _f('scenario.x0', 6.0, 'm', 'robot initial x (section 4)', -1e4, 1e4),
    _f('scenario.y0', 2.0, 'm', 'robot initial y (section 4)', -1e4, 1e4),
    _f('scenario.theta0', math.pi, 'rad', 'robot initial heading (section 4)', -10.0, 10.0),
    _f('scenario.duration', 10.0, 's', 'simulated time T (also the ITSE horizon)', 1e-3, 1e5),
    _f('scenario.dt_control', 0.001, 's', 'control period (multiple of dt_plant)', 1e-4, 1.0),
    _f('scenario.dt_plant', 0.001, 's', 'plant integration step', 1e-5, 0.1),
    _f('scenario.lag_slow', 0.0, 'm', 'time scaling: the reference slows once it leads the robot '
       'along its heading by more than this (0: off, the reference runs on the clock)', 0.0, 100.0),
    _f('scenario.lag_stop', 0.1, 'm', 'time scaling: the reference waits while it leads the robot '
       'by this much (more than scenario.lag_slow)', 1e-6, 100.0),
    # a path as the reference (issue 11): core.path times it
    ParamSpec('path.topic', 'str', 'plan', '-', 'nav_msgs/Path topic (latched or not), when path.file is empty'),
    ParamSpec('path.file', 'str', '', '-', 'waypoints file (CSV x,y[,yaw] with a header, or YAML); '
              'empty: the path comes on path.topic'),
    _f('path.max_lateral_accel', 1.0, 'm/s^2', 'speed cap on curves: v <= sqrt(a_lat / curvature)', 1e-6, 1e3),
    _f('path.max_accel', 0.5, 'm/s^2', 'ramp up from rest and down to the end at this acceleration', 1e-6, 1e3),
    _f('path.max_yaw_rate', 2.0, 'rad/s', 'speed cap on tight turns and hairpins: v <= w_max / curvature',
       1e-6, 1e3, True),
    _f('path.goal_tolerance', 0.05, 'm', 'the run ends once the robot is this close to the held end', 1e-6, 1e3),
    # standing controller and Nav2's follow_path action (issue 21; README "Standing controller")
    ParamSpec('navigation.standing', 'bool', False, '-', 'reference, realtime, a path on '
              'path.topic: a reached goal or an ended navigation idles (no /reference until the '
              'next plan) instead of ending the run (bringup --standing sets it)'),
    ParamSpec('navigation.log_file', 'str', '', '-', 'reference, standing: append one JSON line '
              'per navigation (result, duration, tracking error) to this file (empty: none; '
              'bringup --standing: <run>/navigations.jsonl)'),
    _f('navigation.xy_goal_tolerance', 0.1, 'm', 'follow_path: goal reached within this distance '
       'of the last pose (Nav2 SimpleGoalChecker; its default 0.25)', 1e-4, 1e3),
    _f('navigation.yaw_goal_tolerance', 0.25, 'rad', 'follow_path: and within this heading of '
       'the last pose (Nav2 default 0.25)', 1e-4, 10.0),
    _f('navigation.required_movement_radius', 0.5, 'm', 'follow_path: the robot must move this '
       'far within navigation.movement_time_allowance (Nav2 SimpleProgressChecker)', 0.0, 1e3),
    _f('navigation.movement_time_allowance', 10.0, 's', 'follow_path: a robot that moved less '
       'than navigation.required_movement_radius for this long: FAILED_TO_MAKE_PROGRESS', 0.1, 3600.0),
    _f('navigation.max_tracking_error', 1.0, 'm', 'follow_path: the robot further than this from '
       'the reference aborts the goal with NO_VALID_CONTROL', 1e-3, 1e3),
    _f('navigation.feedback_rate', 10.0, 'Hz', 'follow_path: feedback (distance_to_goal, speed) '
       'and goal checks this often', 1.0, 100.0),
    # paths in map (issue 21 item 9; README "With Nav2", "Paths in map")
    ParamSpec('navigation.global_frame', 'str', 'map', '-', 'follow_path: a path in this frame '
              'is moved into ros.odom_frame (tf2, else navigation.localization_topic)'),
    ParamSpec('navigation.localization_topic', 'str', 'amcl_pose', '-', 'follow_path without '
              'tf2: map -> odom from this geometry_msgs/PoseWithCovarianceStamped and the odom at its stamp'),
    _f('navigation.localization_max_age', 0.0, 's', 'follow_path: a localization pose older than '
       'this is not used (0: any age; AMCL publishes only when it updates)', 0.0, 1e6),
    _f('navigation.odom_timeout', 1.0, 's', 'follow_path: no odometry for this long aborts the '
       'active goal with TF_ERROR (a driver that stopped or restarts)', 0.05, 3600.0),
    _f('navigation.odom_jump', 0.5, 'm', 'follow_path: odometry moving further than this between '
       'two messages, beyond its own speed, aborts the active goal with TF_ERROR (a reset)', 0.01, 1e3),
    # error transform, section 3.1
    _s('strategy.name', 'interception', STRATEGIES, 'desired-orientation strategy theta_d1/2/3'),
    _f('strategy.horizon', 0.3, 's', 'interception horizon T_h', 0.0, 100.0, runtime=True),
    _f('strategy.aim_radius', 0.01, 'm', 'theta_TR and theta_TVR blend into theta_r when their aim '
       'point is closer than this (it reaches the robot where a path starts and ends)', 0.0, 1e3,
       runtime=True),
    _s('strategy.prediction', 'tangent', ('tangent', 'trajectory'),
       'virtual reference: along the current velocity, or the exact future p_r(t+T_h) of the '
       'reference source (its /reference_plan; tangent without one)'),
    # controllers
    _s('controller.name', 'fosmc', CONTROLLERS, 'kinematic control law (fosmc, hptc, kanayama: '
       'tracking the reference with the strategy; rpp, graceful, mppi: Nav2\'s path followers, '
       'no strategy)'),
    # the steady-error term (issue 22 item 3; README "Steady errors"): integral action
    _f('controller.ki_v', 0.0, '1/s^2', 'steady-error term: integral gain on x_e, added to v_c '
       'before the gain compensation and the limits (0: off)', 0.0, 1e4),
    _f('controller.ki_w', 0.0, '1/s^2', 'steady-error term: integral gain on theta_e + ki_y y_e, '
       'added to w_c (0: off)', 0.0, 1e4),
    _f('controller.ki_y', 1.0, 'rad/m', 'steady-error term: weight of y_e in what w_c integrates', 0.0, 1e4),
    _f('controller.i_max_v', 0.5, 'm/s', 'steady-error term: the most it adds to v_c (clamp: '
       'anti-windup, with no integration while a limit acts)', 0.0, 1e3),
    _f('controller.i_max_w', 1.0, 'rad/s', 'steady-error term: the most it adds to w_c', 0.0, 1e3),
    _f('fosmc.phi', 0.5, '-', 'boundary layer thickness (Table 2)', 1e-6, 1e6, runtime=True),
    _f('fosmc.lambda1', 1.0, '-', 'sliding surface weight (Table 2)', 1e-6, 1e6, runtime=True),
    _f('fosmc.lambda2', 6.0, '-', 'sliding surface weight (Table 2)', 0.0, 1e6, runtime=True),
    _f('fosmc.lambda3', 1.0, '-', 'sliding surface weight (Table 2)', 1e-6, 1e6, runtime=True),
    _f('fosmc.singularity_floor', 0.05, '-', 'floor on |lambda2 x_e + lambda3|, as a fraction of lambda3',
       1e-9, 1e6, runtime=True),
    _s('fosmc.lambda2_schedule', 'constant', ('constant', 'bounded'),
       'bounded applies condition (24): lambda2 = lambda3 min(lambda2/lambda3, 1/(|x_e|+1))'),
    _g('fosmc.gains.reference', (32.5166, 44.9584), 'FOSMC [g1, g2] with theta_d1 (Table 3)'),
    _g('fosmc.gains.line_of_sight', (0.9444, 82.9444), 'FOSMC [g1, g2] with theta_d2 (Table 3)'),
    _g('fosmc.gains.interception', (13.1741, 32.7398), 'FOSMC [g1, g2] with theta_d3 (Table 3)'),
    _f('hptc.gamma1', 0.01, '-', 'prescribed-time gain gamma1 (Table 4)', 0.0, 1e6, runtime=True),
    _f('hptc.gamma2', 0.01, '-', 'prescribed-time gain gamma2 (Table 4)', 0.0, 1e6, runtime=True),
    _f('hptc.t_p', 0.001, 's', 'prescribed time t_p (Table 4)', 0.0, 1e5),
    _f('hptc.eps_x', 0.01, 'm', 'floor on |x_e| in (25)-(26)', 1e-9, 1e3),
    _f('hptc.eps_t', 1e-3, 's', 'floor on t_p - t in (25)-(26)', 1e-9, 1e3),
    _f('hptc.phi', 0.2, '-', 'boundary layer of the FOSMC phase (Table 2 phi_e)', 1e-6, 1e6, runtime=True),
    _g('hptc.gains', (43.514, 92.6234), 'FOSMC-phase [g1, g2] (Table 4)'),
    _f('kanayama.k_x', 5.0, '1/s', 'Kanayama (1990) K_x', 0.0, 1e6, runtime=True),
    _f('kanayama.k_y', 10.0, '1/m^2', 'Kanayama (1990) K_y', 0.0, 1e6, runtime=True),
    _f('kanayama.k_theta', 4.0, '1/m', 'Kanayama (1990) K_theta', 0.0, 1e6, runtime=True),
    # Nav2's path followers (issue 24): Regulated Pure Pursuit, Graceful, MPPI; Nav2's names
    *_followers(),
    # command limits (NaN = none, as diff_drive_controller)
    _f('limits.v_max', NAN, 'm/s', 'limit on |v_c|', 0.0, 1e6, True, runtime=True),
    _f('limits.w_max', NAN, 'rad/s', 'limit on |w_c|', 0.0, 1e6, True, runtime=True),
    _f('limits.a_max', NAN, 'm/s^2', 'limit on |dv_c/dt| (while |v_c| shrinks too, unless decel_max)',
       0.0, 1e9, True, runtime=True),
    _f('limits.alpha_max', NAN, 'rad/s^2', 'limit on |dw_c/dt| (while |w_c| shrinks too, unless '
       'alpha_decel_max)', 0.0, 1e9, True, runtime=True),
    # safety envelope (issue 21 item 5): NaN leaves the loop as it was
    _f('limits.v_reverse_max', NAN, 'm/s', 'limit on the reverse speed -v_c (0: never reverse: v_c '
       'clamped to 0, w_c kept; NaN: v_max)', 0.0, 1e6, True, runtime=True),
    _f('limits.decel_max', NAN, 'm/s^2', 'limit on |dv_c/dt| while |v_c| shrinks or changes sign '
       '(NaN: a_max)', 0.0, 1e9, True, runtime=True),
    _f('limits.alpha_decel_max', NAN, 'rad/s^2', 'limit on |dw_c/dt| while |w_c| shrinks or '
       'changes sign (NaN: alpha_max)', 0.0, 1e9, True, runtime=True),
    ParamSpec('limits.saturation', 'str', 'curvature', '-',
              'curvature: when v_c or w_c passes its bound (v_max, v_reverse_max, w_max, the '
              'speed_limit input), both are scaled by one factor, keeping w_c / v_c; per_axis: '
              'each clipped alone', choices=('curvature', 'per_axis'), runtime=True),
    _f('limits.gain_v', 1.0, '-', "gain compensation: v_c divided by the driver's static gain on v, "
       'before the limits', 0.02, 50.0, runtime=True),
    _f('limits.gain_w', 1.0, '-', "gain compensation: w_c divided by the driver's static gain on w, "
       'before the limits', 0.02, 50.0, runtime=True),
    # dynamic controller inside the plant (Figure 2)
    _f('dynamics.k_v', 50.0, '1/s', 'velocity loop gain on v', 0.0, 1e6, runtime=True),
    _f('dynamics.k_w', 50.0, '1/s', 'velocity loop gain on w', 0.0, 1e6, runtime=True),
    _f('dynamics.tau_max', NAN, 'N m', 'wheel torque limit', 0.0, 1e6, True, runtime=True),
    _f('dynamics.wheel_speed_max', NAN, 'rad/s', 'wheel speed limit (the command is scaled, curvature kept)',
       0.0, 1e6, True, runtime=True),
    # perturbation, eq. (30)
    ParamSpec('perturbation.enabled', 'bool', True, '-', 'inject eq. (30) in the window'),
    _f('perturbation.t_start', 3.0, 's', 'window start', 0.0, 1e5),
    _f('perturbation.t_end', 4.0, 's', 'window end', 0.0, 1e5),
    _f('perturbation.v_amp', 4.0, 'm/s', 'dv = v_amp sin(v_freq t + v_phase)', -1e3, 1e3),
    _f('perturbation.v_freq', 2.0, 'rad/s', 'frequency of dv', -1e3, 1e3),
    _f('perturbation.v_phase', -math.pi, 'rad', 'phase of dv', -10.0, 10.0),
    _f('perturbation.w_amp', 3.0, 'rad/s', 'dw = w_amp sin(w_freq t + w_phase)', -1e3, 1e3),
    _f('perturbation.w_freq', 1.0, 'rad/s', 'frequency of dw', -1e3, 1e3),
    _f('perturbation.w_phase', -math.pi, 'rad', 'phase of dw', -10.0, 10.0),
    _f('perturbation.torque_amp', 0.0, 'N m', 'torque disturbance on both wheels, amplitude', -1e3, 1e3),
    _f('perturbation.torque_freq', 0.0, 'rad/s', 'torque disturbance frequency (0: constant)', -1e3, 1e3),
    # metrics
    _f('metrics.eps_c', 0.05, 'm, rad', 'convergence band for T_c', 1e-9, 1e3),
    _f('metrics.progress_weight', 1.0, '-', 'J_path: weight of the lag l (the arc length the robot is '
       'behind the reference\'s pace) beside the cross-track error d: sum t (d^2 + w l^2) dt (core.path_cost)',
       0.0, 1e6),
    # ROS graph (nodes only; ignored offline)
    _s('ros.mode', 'realtime', ('lockstep', 'realtime'),
       'plant owns /clock, or wall-clock timers (bringup: lockstep when it starts the plant and '
       'the config says nothing)'),
    ParamSpec('ros.cmd_vel_stamped', 'bool', True, '-', 'cmd_vel as TwistStamped (else Twist)'),
    _f('ros.input_timeout', 0.2, 's', 'controller: inputs older than this (steady clock) give zero '
       'command; realtime: the longest time step of the acceleration limits', 1e-3, 60.0),
    _f('ros.stale_zero_duration', 1.0, 's', 'controller: while inputs are stale, zero is sent (at '
       'most 20 Hz) for this long, then nothing until fresh inputs return', 0.0, 3600.0),
    _f('ros.stamp_tolerance', 0.5, 's', 'controller, error transform: an input stamped further '
       'ahead of the node clock than this is refused', 0.0, 3600.0),
    _f('ros.cmd_vel_timeout', 0.5, 's', 'plant: a command older than this brakes to zero', 1e-3, 60.0),
    _f('ros.odom_rate', 0.0, 'Hz', 'realtime: odom and reference publish rate (0: 1/dt_control)', 0.0, 1e4),
    _f('ros.lockstep_resend', 0.5, 's', 'lockstep: republish the current step if no command came', 0.01, 60.0),
    _f('ros.lockstep_stall_timeout', 10.0, 's', 'bringup, lockstep: no step for this long stops the '
       'run (exit 1), naming the node whose output stopped', 0.5, 3600.0),
    ParamSpec('ros.wait_for_subscribers', 'int', 0, '-',
              'lockstep: the plant holds step 0 (up to 10 s) until every topic has the graph\'s '
              'subscribers plus this many more (1 for a recorder)', 0, 100),
    _f('ros.start_time', 0.0, 's', 'realtime: epoch time of scenario t = 0 (0: when the node starts)', 0.0, 1e11),
    ParamSpec('ros.rt_priority', 'int', 0, '-',
              'realtime: SCHED_FIFO priority of the control chain\'s processes (reference, error '
              'transform, controller, plant; not the recorder), as ros2_control runs its loop; '
              'needs CAP_SYS_NICE or ulimit -r, else a warning (0: normal scheduling)', 0, 98),
    ParamSpec('ros.odom_frame', 'str', 'odom', '-', 'fixed frame id'),
    ParamSpec('ros.base_frame', 'str', 'base_link', '-', 'robot frame id'),
    _f('ros.viz_rate', 20.0, 'Hz', '/markers (error transform) and /tf odom -> base_link (plant) at most '
       'this often, by message stamp (0: neither)', 0.0, 1e4),
    ParamSpec('ros.footprint', 'float_array', [0.3, 0.3], 'm', 'robot footprint [length, width] drawn on '
              '/markers (width: the track 2 L of Table 1)', 0.0, 100.0, length=2),
    # recorder node (bag writing; the bag directory and topic lists are its own parameters)
    _s('recorder.compression', 'zstd', ('zstd', 'lz4', 'none'), 'chunk compression of the MCAP files'),
    ParamSpec('recorder.chunk_size', 'int', 64 * 1024, 'bytes',
              'uncompressed chunk size; a recorder killed loses at most the open chunk', 1024, 1e8),
    ParamSpec('recorder.max_bag_size', 'int', 0, 'bytes',
              'split into bag_0.mcap, bag_1.mcap, ... at this file size, as rosbag2 --max-bag-size '
              '(0: no split)', 0, 1e15),
    _f('recorder.max_bag_duration', 0.0, 's', 'split when a file spans this long, as rosbag2 '
       '--max-bag-duration (0: no split)', 0.0, 1e7),
    ParamSpec('recorder.max_files', 'int', 0, '-',
              'rotation: keep the newest this many files of a split bag (max_bag_size or '
              'max_bag_duration), deleting the oldest first, so a standing session can run '
              'for days (0: keep all)', 0, 1e9),
    ParamSpec('recorder.max_total_size', 'int', 16 * 2**30, 'bytes',
              'stop writing (bag closed, one report) at this total size (0: no cap); 16 GiB is '
              'about 16 h of the whole graph at 1 kHz (0.3 MB/s, zstd): only a forgotten '
              'recorder meets it', 0, 1e15),
    ParamSpec('recorder.min_free_space', 'int', 64 * 2**20, 'bytes',
              'stop writing (bag closed, one report) when its disk has less free (0: no floor); '
              '64 MiB keeps a full disk away (the system and the node logs still work) without '
              'refusing to record on a small disk', 0, 1e15),
    _f('recorder.flush_period', 1.0, 's', 'finish the open chunk at least this often (bounds '
       'what a crash loses in time)', 0.01, 3600.0),
    _f('recorder.discovery_period', 0.2, 's', 'look for new topics, publishers, QoS and types this '
       'often', 0.01, 60.0),
)

SPEC_BY_NAME = {s.name: s for s in SPECS}


def defaults() -> dict[str, Any]:
    """Flat ``{dotted name: default}`` for every parameter."""
    return {s.name: (list(s.default) if s.kind == 'float_array' else s.default) for s in SPECS}

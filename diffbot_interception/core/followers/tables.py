"""The parameter tables of Regulated Pure Pursuit and Graceful (Nav2 Jazzy's names and defaults).

Kept apart from the kernels (:mod:`.rpp`, :mod:`.graceful`) so that :mod:`..spec` can read
them without importing numba.  Sources: the kernels' docstrings (``parameter_handler.cpp``
of each Nav2 package, branch jazzy, commit f4108e5b1c2b).
"""
from __future__ import annotations

import math

from diffbot_interception.core.followers.param_table import Param

RPP_TABLE = (
    Param('desired_linear_vel', 0.5, 'm/s', 'cruise speed', 0.0, 100.0),
    Param('lookahead_dist', 0.6, 'm', 'lookahead distance (fixed)', 1e-3, 100.0),
    Param('min_lookahead_dist', 0.3, 'm', 'lower clip of the velocity-scaled lookahead', 1e-3, 100.0),
    Param('max_lookahead_dist', 0.9, 'm', 'upper clip of the velocity-scaled lookahead', 1e-3, 100.0),
    Param('lookahead_time', 1.5, 's', 'lookahead = |v| * lookahead_time when scaled', 0.0, 100.0),
    Param('use_velocity_scaled_lookahead_dist', False, '-', 'scale the lookahead with |v|', kind='bool'),
    Param('use_regulated_linear_velocity_scaling', True, '-', 'slow down on curvature', kind='bool'),
    Param('regulated_linear_scaling_min_radius', 0.9, 'm', 'radius below which speed is scaled', 1e-6, 100.0),
    Param('regulated_linear_scaling_min_speed', 0.25, 'm/s', 'floor of the regulated speed', 0.0, 100.0),
    Param('approach_velocity_scaling_dist', 0.6, 'm', 'remaining path length below which it slows', 0.0, 100.0),
    Param('min_approach_linear_velocity', 0.05, 'm/s', 'floor of the approach speed', 0.0, 100.0),
    Param('use_fixed_curvature_lookahead', False, '-', 'curvature from its own lookahead', kind='bool'),
    Param('curvature_lookahead_dist', 0.6, 'm', 'that lookahead distance', 1e-3, 100.0),
    Param('use_rotate_to_heading', True, '-', 'rotate in place toward path / goal heading', kind='bool'),
    Param('rotate_to_heading_min_angle', 0.785, 'rad', 'angle to the carrot above which it rotates', 0.0, math.pi),
    Param('rotate_to_heading_angular_vel', 1.8, 'rad/s', 'in-place rotation speed', 0.0, 100.0),
    Param('max_angular_accel', 3.2, 'rad/s^2', 'in-place rotation acceleration', 1e-6, 1e3),
    Param('max_robot_pose_search_dist', 1.5, 'm', 'arc length searched for the closest pose', 0.0, 1e6),
    Param('local_extent', 1.5, 'm', 'poses farther than this are dropped (Nav2: half the local costmap)', 1e-3, 1e6),
    Param('xy_goal_tolerance', 0.25, 'm', 'goal checker and rotate-to-goal distance', 0.0, 100.0),
    Param('yaw_goal_tolerance', 0.25, 'rad', 'goal checker heading tolerance', 0.0, math.pi),
)

GRACEFUL_TABLE = (
    Param('k_phi', 2.0, '-', 'gain of the target orientation phi', 0.0, 1e3),
    Param('k_delta', 1.0, '-', 'gain of the steering angle delta', 0.0, 1e3),
    Param('beta', 0.4, '-', 'speed reduction with curvature', 0.0, 1e3),
    Param('lambda', 2.0, '-', 'exponent of |kappa| in the speed law', 0.0, 10.0),
    Param('v_linear_min', 0.1, 'm/s', 'lowest speed while following', 0.0, 100.0),
    Param('v_linear_max', 0.5, 'm/s', 'highest speed', 1e-6, 100.0),
    Param('v_angular_max', 1.0, 'rad/s', 'highest angular speed', 1e-6, 100.0),
    Param('v_angular_min_in_place', 0.25, 'rad/s', 'lowest in-place rotation speed', 0.0, 100.0),
    Param('slowdown_radius', 1.5, 'm', 'distance to the target below which it slows', 1e-6, 100.0),
    Param('min_lookahead', 0.25, 'm', 'nearest motion target', 0.0, 100.0),
    Param('max_lookahead', 1.0, 'm', 'farthest motion target', 1e-3, 100.0),
    Param('initial_rotation', True, '-', 'rotate toward the target before moving', kind='bool'),
    Param('initial_rotation_tolerance', 0.75, 'rad', 'angle below which the initial rotation ends', 0.0, math.pi),
    Param('prefer_final_rotation', True, '-', 'near the goal ignore its heading (rotate there)', kind='bool'),
    Param('rotation_scaling_factor', 0.5, '-', 'in-place w = factor * angle * v_angular_max', 0.0, 10.0),
    Param('max_robot_pose_search_dist', 1.5, 'm', 'arc length searched for the closest pose', 0.0, 1e6),
    Param('local_extent', 1.5, 'm', 'poses farther than this are dropped (Nav2: half the local costmap)', 1e-3, 1e6),
    Param('xy_goal_tolerance', 0.25, 'm', 'goal checker and final-rotation distance', 0.0, 100.0),
    Param('yaw_goal_tolerance', 0.25, 'rad', 'goal checker heading tolerance', 0.0, math.pi),
)

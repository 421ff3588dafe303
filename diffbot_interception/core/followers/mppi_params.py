"""MPPI's parameters (Nav2 Jazzy's names and defaults), its state vector and its buffers.

Sources: ros-navigation/navigation2, branch jazzy, commit f4108e5b1c2b,
``nav2_mppi_controller/src/optimizer.cpp`` (``getParams``), the critics' ``initialize``,
``src/path_handler.cpp`` and README.md.  Ours (not Nav2's): ``shift_control_sequence``
(Nav2 shifts only when the control period equals ``model_dt``; here the warm start is
shifted by period / model_dt, which is Nav2's shift in that case), the goal checker's
tolerances, and ``model_tau_v``, ``model_tau_w``, ``model_delay`` (the identified velocity
lag of :mod:`.velocity_lag` in the rollout; all 0 = Nav2's DiffDrive model).
"""
from __future__ import annotations

import math

import numpy as np

from diffbot_interception.core.followers.param_table import Param, pack

TABLE = (
    Param('batch_size', 1000, '-', 'sampled control sequences per iteration', 1, 100000, 'int'),
    Param('time_steps', 56, '-', 'steps of the horizon', 2, 10000, 'int'),
    Param('model_dt', 0.05, 's', 'step of the horizon', 1e-4, 10.0),
    Param('iteration_count', 1, '-', 'optimizer iterations per call', 1, 100, 'int'),
    Param('temperature', 0.3, '-', 'softmax temperature of the costs', 1e-6, 1e6),
    Param('gamma', 0.015, '-', 'weight of the control cost gamma / sigma^2 u (u + eps)', 0.0, 1e6),
    Param('vx_std', 0.2, 'm/s', 'sampling std of v', 1e-6, 100.0),
    Param('wz_std', 0.4, 'rad/s', 'sampling std of w', 1e-6, 100.0),
    Param('vx_max', 0.5, 'm/s', 'highest v of the sequence', -100.0, 100.0),
    Param('vx_min', -0.35, 'm/s', 'lowest v of the sequence', -100.0, 100.0),
    Param('wz_max', 1.9, 'rad/s', 'highest |w| of the sequence', 0.0, 100.0),
    Param('ax_max', 3.0, 'm/s^2', 'highest acceleration', 0.0, 1e4),
    Param('ax_min', -3.0, 'm/s^2', 'highest deceleration (negative)', -1e4, 0.0),
    Param('az_max', 3.5, 'rad/s^2', 'highest |angular acceleration|', 0.0, 1e4),
    Param('regenerate_noises', False, '-', 'new noise every call (Nav2: drawn once per reset)', kind='bool'),
    Param('shift_control_sequence', True, '-', 'shift the warm start by period / model_dt', kind='bool'),
    Param('prune_distance', 1.5, 'm', 'arc length of the plan ahead of the closest pose', 1e-3, 1e6),
    Param('max_robot_pose_search_dist', 1.5, 'm', 'arc length searched for the closest pose', 0.0, 1e6),
    Param('PathFollowCritic.cost_weight', 5.0, '-', 'path follow weight', 0.0, 1e6),
    Param('PathFollowCritic.cost_power', 1, '-', 'path follow power', 1, 10, 'int'),
    Param('PathFollowCritic.offset_from_furthest', 6, '-', 'poses after the furthest reached', 0, 1e6, 'int'),
    Param('PathFollowCritic.threshold_to_consider', 1.4, 'm', 'off within this of the goal', 0.0, 1e6),
    Param('PathAngleCritic.cost_weight', 2.2, '-', 'path angle weight', 0.0, 1e6),
    Param('PathAngleCritic.cost_power', 1, '-', 'path angle power', 1, 10, 'int'),
    Param('PathAngleCritic.offset_from_furthest', 4, '-', 'poses after the furthest reached', 0, 1e6, 'int'),
    Param('PathAngleCritic.threshold_to_consider', 0.5, 'm', 'off within this of the goal', 0.0, 1e6),
    Param('PathAngleCritic.max_angle_to_furthest', 0.785398, 'rad', 'on above this heading error', 0.0, math.pi),
    Param('PathAngleCritic.mode', 0, '-', '0 forward, 1 no preference, 2 path orientations', 0, 2, 'int'),
    Param('GoalCritic.cost_weight', 5.0, '-', 'goal weight', 0.0, 1e6),
    Param('GoalCritic.cost_power', 1, '-', 'goal power', 1, 10, 'int'),
    Param('GoalCritic.threshold_to_consider', 1.4, 'm', 'on within this of the goal', 0.0, 1e6),
    Param('PathAlignCritic.enabled', False, '-', 'path align critic on (off: issue 24 names three critics)',
          kind='bool'),
    Param('PathAlignCritic.cost_weight', 10.0, '-', 'path align weight', 0.0, 1e6),
    Param('PathAlignCritic.cost_power', 1, '-', 'path align power', 1, 10, 'int'),
    Param('PathAlignCritic.offset_from_furthest', 20, '-', 'on once the furthest reached is this far', 0, 1e6, 'int'),
    Param('PathAlignCritic.trajectory_point_step', 4, '-', 'stride of the trajectory points compared', 1, 1000, 'int'),
    Param('PathAlignCritic.threshold_to_consider', 0.5, 'm', 'off within this of the goal', 0.0, 1e6),
    Param('PathAlignCritic.use_path_orientations', False, '-', 'add the yaw error to the distance', kind='bool'),
    Param('xy_goal_tolerance', 0.25, 'm', 'goal checker distance', 0.0, 100.0),
    Param('yaw_goal_tolerance', 0.25, 'rad', 'goal checker heading tolerance', 0.0, math.pi),
    Param('model_tau_v', 0.0, 's', 'identified time constant of v (0: none)', 0.0, 10.0),
    Param('model_tau_w', 0.0, 's', 'identified time constant of w (0: none)', 0.0, 10.0),
    Param('model_delay', 0.0, 's', 'identified command delay (0: none)', 0.0, 10.0),
)
(BATCH_SIZE, TIME_STEPS, MODEL_DT, ITERATION_COUNT, TEMPERATURE, GAMMA, VX_STD, WZ_STD, VX_MAX,
 VX_MIN, WZ_MAX, AX_MAX, AX_MIN, AZ_MAX, REGENERATE_NOISES, SHIFT, PRUNE_DISTANCE,
 MAX_SEARCH_DIST, PF_WEIGHT, PF_POWER, PF_OFFSET, PF_THRESHOLD, PA_WEIGHT, PA_POWER, PA_OFFSET,
 PA_THRESHOLD, PA_MAX_ANGLE, PA_MODE, G_WEIGHT, G_POWER, G_THRESHOLD, AL_ENABLED, AL_WEIGHT,
 AL_POWER, AL_OFFSET, AL_STEP, AL_THRESHOLD, AL_ORIENTATIONS, XY_GOAL_TOL, YAW_GOAL_TOL,
 MODEL_TAU_V, MODEL_TAU_W, MODEL_DELAY) = range(len(TABLE))
#: summ[b]: the trajectory's end (x, y, yaw), its mean distance to the goal, then every
#: ``trajectory_point_step``-th point (x, y, yaw) from its first, for the path align critic
S_X, S_Y, S_YAW, S_GOAL, S_STRIDED = 0, 1, 2, 3, 4

#: commands remembered for the delay model (sent[0] = the last one sent)
SENT_LEN = 64
#: the state vector aux: first pose not passed, goal checker latch, noise drawn (0/1),
#: the noise generator's state (xorshift64, two 32-bit halves), calls so far, the
#: Savitzky-Golay history (4 x (v, w), oldest first), then SENT_LEN x (v, w) sent commands
A_INDEX, A_GOAL_XY, A_NOISE_READY, A_RNG_HI, A_RNG_LO, A_CALLS, A_HIST = 0, 1, 2, 3, 4, 5, 6
A_SENT = A_HIST + 8
N_AUX = A_SENT + 2 * SENT_LEN
_MASK = (1 << 64) - 1


def pack_mppi(overrides=None) -> np.ndarray:
    """The parameter vector ``mp`` (slots above) from Nav2's names; ValueError if bad."""
    mp = pack(TABLE, 'mppi', overrides)
    if mp[VX_MIN] > mp[VX_MAX]:
        raise ValueError('mppi: need vx_min <= vx_max')
    return mp


def _splitmix64(x: int) -> int:
    x = (x + 0x9E3779B97F4A7C15) & _MASK
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK
    return x ^ (x >> 31)


def mppi_state(mp, seed: int):
    """A fresh state for a new plan (Nav2's ``reset``): ``(seq, aux, noise)``.

    ``seq`` (time_steps, 2): the control sequence (v [m/s], w [rad/s]), the warm start;
    ``aux`` (N_AUX,): see the ``A_*`` slots; the noise generator is seeded from ``seed``
    (any int >= 0, splitmix64); ``noise`` (batch_size, time_steps, 2): the sampled noise,
    drawn on the first call (and on every call with ``regenerate_noises``).
    """
    if int(seed) < 0:
        raise ValueError(f'mppi: seed must be an integer >= 0, got {seed!r}')
    b, t = int(mp[BATCH_SIZE]), int(mp[TIME_STEPS])
    aux = np.zeros(N_AUX)
    s = _splitmix64(int(seed)) or 1  # xorshift's state must not be 0
    aux[A_RNG_HI], aux[A_RNG_LO] = float(s >> 32), float(s & 0xFFFFFFFF)
    return np.zeros((t, 2)), aux, np.zeros((b, t, 2))


def mppi_scratch(mp):
    """Work arrays of one call, ``(cv, summ, costs)``: cv (batch_size, time_steps, 2) the
    sampled controls after the acceleration clip; summ (batch_size, 4 + 3 m) each
    trajectory's summary (the ``S_*`` slots; m = ceil(time_steps / trajectory_point_step)
    strided points); costs (batch_size,).  Overwritten by every call; may be shared by
    runs that do not step at the same time."""
    b, t = int(mp[BATCH_SIZE]), int(mp[TIME_STEPS])
    m = -(-t // int(mp[AL_STEP]))
    return np.zeros((b, t, 2)), np.zeros((b, S_STRIDED + 3 * m)), np.zeros(b)

"""The offline simulator's time scaling (issue 21 item 4): the rule of core.time_scaling per
control step, cross-checked in Python from the run's own odometry; a robot that cannot keep
up is waited for; the clock's runs (lag_slow 0, the paper) are untouched."""

import numpy as np
import pytest

from diffbot_interception.core.params import default_config_path, load_config
from diffbot_interception.core.reference import build_reference, offline_anchor
from diffbot_interception.core.simulate import simulate
from diffbot_interception.core.time_scaling import along_lag, progress_rate
from diffbot_interception.core.trajectories import reference_state

#: a profile-like robot whose driver saturates at half the reference's speed
SLOW = {'scenario.trajectory': 'circle', 'scenario.v_d': 0.3, 'scenario.w_d': 0.6,
        'scenario.anchor': 'robot', 'scenario.ref_x0': 0.0, 'scenario.ref_y0': 0.0,
        'scenario.ref_theta0': 0.0, 'scenario.x0': 0.0, 'scenario.y0': 0.0, 'scenario.theta0': 0.0,
        'scenario.duration': 6.0, 'scenario.dt_control': 0.02, 'scenario.dt_plant': 0.002,
        'plant.model': 'velocity_lag', 'plant.v_max': 0.15, 'plant.tau_v': 0.05, 'plant.tau_w': 0.05,
        'perturbation.enabled': False, 'controller.name': 'kanayama', 'strategy.name': 'reference',
        'sensing.noise_xy': 0.002, 'sensing.seed': 3}


def _run(**over):
    cfg = load_config(default_config_path(), {**SLOW, **over})
    return cfg, simulate(cfg)


def test_each_step_follows_the_rule_from_its_own_odometry():
    cfg, res = _run(**{'scenario.lag_slow': 0.01, 'scenario.lag_stop': 0.08})
    tp = build_reference(cfg, anchor_pose=offline_anchor(cfg)).tp
    ref, odom, dt = res.reference(0), res.odom[0], cfg.scenario.dt_control
    tau, rate = 0.0, 1.0
    for k in range(res.t.shape[0]):
        tau = tau + rate * dt if k else 0.0
        x, y, th, v, w = reference_state(tp, tau)[:5]
        rate = progress_rate(along_lag(odom[k, 0], odom[k, 1], x, y, th), 0.01, 0.08)
        assert ref[k] == pytest.approx((x, y, th, v * rate, w * rate), abs=1e-9), k


def test_a_robot_that_cannot_keep_up_is_waited_for_and_not_on_the_clock():
    _, scaled = _run(**{'scenario.lag_slow': 0.01, 'scenario.lag_stop': 0.08})
    _, clock = _run()
    def lead(res):  # the reference's lead over the robot [m], per step
        return np.hypot(*(res.reference(0)[:, :2] - res.state[0, :, :2]).T)
    # saturated at 0.15 m/s: on the clock the reference falls behind by about 0.15 m each second
    assert lead(clock).max() > 0.35
    # scaled: it waits within lag_stop along its heading (plus the robot's lateral error)
    assert lead(scaled)[25:].max() < 0.12
    # and the feedback asks less of the saturated driver than on the clock
    assert np.abs(scaled.cmd[0, 25:, 0]).max() < np.abs(clock.cmd[0, 25:, 0]).max()
    assert not np.array_equal(scaled.reference(0), scaled.ref)


def test_the_clock_runs_track_the_shared_reference():
    _, res = _run()
    assert np.array_equal(res.reference(0), res.ref)
    assert np.array_equal(res.run_ref[0], res.ref)

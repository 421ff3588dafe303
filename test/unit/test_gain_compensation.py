"""Issue 22 item 3: the controller compensates a known static gain of the driver.

The command pipeline's last stages (core.controllers.limit_command): the law's command is
divided by limits.gain_v / gain_w, then the safety envelope (command space) clips it.  In
closed loop (the batch simulator, the velocity_lag plant with k_w 0.4 as a skid-steer's
yaw), compensating the gain removes the path error the uncompensated loop keeps.
"""
import math

import numpy as np
import pytest

from diffbot_interception.core.controllers import limit_command, pack_limits
from diffbot_interception.core.params import default_config_path, load_config
from diffbot_interception.tools.simulation import simulate_combo


def test_commands_are_divided_by_the_gain_before_the_limits():
    cfg = load_config(default_config_path('real_robot.yaml'))
    def limits(saturation):
        return pack_limits(cfg.limits.__class__(**{**cfg.limits.__dict__, 'v_max': 0.3,
                                                   'w_max': 1.0, 'a_max': math.nan,
                                                   'alpha_max': math.nan, 'gain_v': 0.5,
                                                   'gain_w': 0.4, 'saturation': saturation}))
    per_axis, curvature = limits('per_axis'), limits('curvature')
    for lp in (per_axis, curvature):
        assert limit_command(0.1, 0.2, 0.0, 0.0, 0.0, lp)[:2] == pytest.approx((0.2, 0.5))
        assert limit_command(math.nan, 0.6, 0.0, 0.0, 0.0, lp) == (0.0, 0.0, 1)
    # compensated (0.4, 1.5): each clipped alone, or both scaled by 1/1.5 (curvature kept)
    assert limit_command(0.2, 0.6, 0.0, 0.0, 0.0, per_axis)[:2] == pytest.approx((0.3, 1.0))
    assert limit_command(0.2, 0.6, 0.0, 0.0, 0.0, curvature)[:2] == pytest.approx((0.4 / 1.5, 1.0))


def _run(gain_w, k_w=0.4):
    cfg = load_config(default_config_path('real_robot.yaml')).replace(**{
        'plant.model': 'velocity_lag', 'plant.tau_v': 0.06, 'plant.tau_w': 0.08,
        'plant.k_w': k_w, 'plant.delay': 0.02, 'limits.gain_w': gain_w,
        'perturbation.enabled': False})
    entry, _ = simulate_combo(cfg, cfg.strategy.name, cfg.controller.name, None)
    return entry


@pytest.mark.parametrize('k_w', [0.4, 0.6])
def test_compensating_the_identified_gain_tracks_where_ignoring_it_does_not(k_w):
    ignored, compensated = _run(1.0, k_w), _run(k_w, k_w)
    print(f'k_w {k_w}: J_own ignored {ignored["J_itse_own"]:.4g}, compensated '
          f'{compensated["J_itse_own"]:.4g}')
    assert compensated['J_itse_own'] < 0.5 * ignored['J_itse_own']
    assert np.isfinite(compensated['J_itse_own'])

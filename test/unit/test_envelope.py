"""The safety envelope of core.controllers.limit_command (issue 21 item 5), by hand-derived cases.

Reverse limit (0: never reverse), deceleration apart from acceleration, curvature kept
when v or w saturates (per_axis restores clipping), Nav2's SpeedLimit (absolute and
percentage), and the defaults leaving the old limits as they were.
"""
import math

import numpy as np
import pytest

from diffbot_interception.core import controllers as ctl
from diffbot_interception.core.controllers import limit_command, speed_caps
from diffbot_interception.core.params import ConfigError, config_from_flat
from diffbot_interception.core.spec import defaults

nan = math.nan


def lp(**kw):
    """A limits vector: every slot NaN but those named (lower-case slot names)."""
    out = np.full(ctl.N_LIMITS, nan)
    out[ctl.KEEP_CURVATURE] = 1.0
    out[ctl.GAIN_V] = out[ctl.GAIN_W] = 1.0  # no gain compensation
    for key, value in kw.items():
        out[getattr(ctl, key.upper())] = value
    return out


def test_reverse_limit_zero_clamps_v_to_zero_and_keeps_w():
    for keep in (1.0, 0.0):
        v, w, nf = limit_command(-0.4, 0.7, 0.0, 0.0, 0.0, lp(v_reverse=0.0, keep_curvature=keep))
        assert (v, w, nf) == (0.0, 0.7, 0)
    v, w, _ = limit_command(0.4, 0.7, 0.0, 0.0, 0.0, lp(v_reverse=0.0))
    assert (v, w) == (0.4, 0.7)  # forward untouched


def test_reverse_limit_below_forward_limit():
    # v_max 1, reverse 0.25: -1 scaled to -0.25, w with it (curvature), or clipped alone
    v, w, _ = limit_command(-1.0, 2.0, 0.0, 0.0, 0.0, lp(v_max=1.0, v_reverse=0.25))
    assert v == pytest.approx(-0.25) and w == pytest.approx(0.5)
    v, w, _ = limit_command(-1.0, 2.0, 0.0, 0.0, 0.0,
                            lp(v_max=1.0, v_reverse=0.25, keep_curvature=0.0))
    assert v == pytest.approx(-0.25) and w == 2.0
    v, _, _ = limit_command(0.9, 0.0, 0.0, 0.0, 0.0, lp(v_max=1.0, v_reverse=0.25))
    assert v == 0.9


def test_deceleration_limit_apart_from_acceleration():
    limits = lp(a_max=1.0, decel=4.0, alpha_max=2.0, alpha_decel=8.0)
    dt = 0.1
    # speeding up from 0.5 to 2: +a_max dt = +0.1; slowing from 0.5 to 0: -decel dt = -0.4
    assert limit_command(2.0, 0.0, 0.5, 0.0, dt, limits)[0] == pytest.approx(0.6)
    assert limit_command(0.0, 0.0, 0.5, 0.0, dt, limits)[0] == pytest.approx(0.1)
    # reversing from +0.5 towards -2: a change of sign is braking: -0.4
    assert limit_command(-2.0, 0.0, 0.5, 0.0, dt, limits)[0] == pytest.approx(0.1)
    # backwards the same: from -0.5 speeding up to -2 is -0.1, braking to 0 is +0.4
    assert limit_command(-2.0, 0.0, -0.5, 0.0, dt, limits)[0] == pytest.approx(-0.6)
    assert limit_command(0.0, 0.0, -0.5, 0.0, dt, limits)[0] == pytest.approx(-0.1)
    # angular: up alpha_max dt = 0.2, down alpha_decel dt = 0.8
    assert limit_command(0.0, 3.0, 0.0, 1.0, dt, limits)[1] == pytest.approx(1.2)
    assert limit_command(0.0, -3.0, 0.0, 1.0, dt, limits)[1] == pytest.approx(0.2)
    # no decel limit: braking is limited by a_max as before
    old = lp(a_max=1.0)
    assert limit_command(0.0, 0.0, 0.5, 0.0, dt, old)[0] == pytest.approx(0.4)


def test_curvature_kept_when_w_saturates():
    # w 4 over w_max 2: both halved, v / w = 0.25 kept
    v, w, _ = limit_command(1.0, 4.0, 0.0, 0.0, 0.0, lp(v_max=5.0, w_max=2.0))
    assert (v, w) == pytest.approx((0.5, 2.0)) and v / w == pytest.approx(1.0 / 4.0)
    # both over: the tighter factor wins (v 3 / v_max 1 = 1/3 against w 4 / 2 = 1/2)
    v, w, _ = limit_command(3.0, -4.0, 0.0, 0.0, 0.0, lp(v_max=1.0, w_max=2.0))
    assert (v, w) == pytest.approx((1.0, -4.0 / 3.0))
    # per_axis: each clipped alone (the old behaviour), the path bent
    v, w, _ = limit_command(1.0, 4.0, 0.0, 0.0, 0.0, lp(v_max=5.0, w_max=2.0, keep_curvature=0.0))
    assert (v, w) == (1.0, 2.0)


def test_no_limits_and_non_finite():
    assert limit_command(3.0, -7.0, 1.0, 1.0, 0.01, lp()) == (3.0, -7.0, 0)
    assert limit_command(nan, 1.0, 0.0, 0.0, 0.01, lp(v_max=1.0)) == (0.0, 0.0, 1)


def test_speed_limit_absolute_and_percentage():
    assert all(math.isnan(c) for c in speed_caps(0.0, False, 1.0, 2.0))    # 0: none
    assert all(math.isnan(c) for c in speed_caps(100.0, True, 1.0, 2.0))   # 100 %: none
    assert all(math.isnan(c) for c in speed_caps(0.0, True, 1.0, 2.0))     # 0: none
    assert speed_caps(25.0, True, 0.8, 2.0) == pytest.approx((0.2, 0.5))
    v_cap, w_cap = speed_caps(0.3, False, 0.8, 2.0)
    assert v_cap == 0.3 and math.isnan(w_cap)
    for bad in ((-1.0, False), (nan, False), (101.0, True), (math.inf, False)):
        with pytest.raises(ValueError, match='speed_limit'):
            speed_caps(*bad, 1.0, 1.0)
    # applied: absolute 0.3 m/s caps v (curvature: w follows), 50 % halves both bounds
    limits = lp(v_max=0.8, w_max=2.0)
    limits[ctl.V_CAP], limits[ctl.W_CAP] = speed_caps(0.3, False, 0.8, 2.0)
    assert limit_command(0.6, 1.0, 0.0, 0.0, 0.0, limits)[:2] == pytest.approx((0.3, 0.5))
    limits[ctl.V_CAP], limits[ctl.W_CAP] = speed_caps(50.0, True, 0.8, 2.0)
    assert limit_command(0.2, 2.0, 0.0, 0.0, 0.0, limits)[:2] == pytest.approx((0.1, 1.0))
    assert limit_command(-0.8, 0.0, 0.0, 0.0, 0.0, limits)[:2] == pytest.approx((-0.4, 0.0))


def test_keys_defaults_and_checks():
    flat = defaults()
    assert math.isnan(flat['limits.v_reverse_max']) and math.isnan(flat['limits.decel_max'])
    assert math.isnan(flat['limits.alpha_decel_max']) and flat['limits.saturation'] == 'curvature'
    cfg = config_from_flat({**flat, 'limits.saturation': 'per_axis', 'limits.v_reverse_max': 0.0})
    packed = ctl.pack_limits(cfg.limits)
    assert packed[ctl.KEEP_CURVATURE] == 0.0 and packed[ctl.V_REVERSE] == 0.0
    assert math.isnan(packed[ctl.V_CAP]) and math.isnan(packed[ctl.W_CAP])
    for key, value in (('limits.saturation', 'both'), ('limits.decel_max', -1.0)):
        with pytest.raises(ConfigError, match=key.replace('.', r'\.')):
            config_from_flat({**flat, key: value})

"""What the batch simulator leaves out when a batch does not use it gives the same bits.

core.unlimited replaces the command envelope of a batch without limits by the operations
limit_command then performs; transform.desired_orientation skips hypot when the aim point
is surely beyond aim_radius; a cost batch compiles no record code.  Each is checked for
exact equality (not a tolerance) against the full path it replaces.
"""
import math

import numpy as np
import pytest

from diffbot_interception.core import rollout
from diffbot_interception.core import simulate as sim
from diffbot_interception.core.angles import wrap_angle
from diffbot_interception.core.controllers import KEEP_CURVATURE, limit_command, pack_limits
from diffbot_interception.core.params import load_config
from diffbot_interception.core.timebase import Timing
from diffbot_interception.core.transform import INTERCEPTION, desired_orientation
from diffbot_interception.core.unlimited import any_limited, limit_command_as


@pytest.fixture(scope='module')
def paper(paper_yaml):
    return load_config(paper_yaml, {'scenario.duration': 0.5})


def test_any_limited_sees_every_bound_and_gain(paper):
    assert not any_limited(pack_limits(paper.limits))
    for key, value in (('limits.v_max', 2.0), ('limits.alpha_decel_max', 5.0),
                       ('limits.v_reverse_max', 0.0), ('limits.gain_v', 0.5), ('limits.gain_w', 2.0)):
        assert any_limited(pack_limits(paper.replace(**{key: value}).limits)), key
    rows = np.stack([pack_limits(paper.limits), pack_limits(paper.replace(**{'limits.w_max': 1.0}).limits)])
    assert any_limited(rows) and not any_limited(rows[:1])


@pytest.mark.parametrize('curvature', [0.0, 1.0])
def test_unlimited_command_is_limit_command_bit_for_bit(paper, curvature):
    lp = pack_limits(paper.limits)
    lp[KEEP_CURVATURE] = curvature
    rng = np.random.default_rng(3)
    vals = np.concatenate([rng.normal(0, 10, 400), [0.0, -0.0, 1e300, -1e-300, math.inf, math.nan]])
    for fn in (limit_command_as, limit_command_as.py_func):
        for v, w, vp, wp in rng.choice(vals, (300, 4)):
            for dt in (1e-3, 0.0):
                got, want = fn(False, v, w, vp, wp, dt, lp), limit_command(v, w, vp, wp, dt, lp)
                np.testing.assert_array_equal(np.array(got, dtype=float), np.array(want, dtype=float))


def test_desired_orientation_without_hypot_is_unchanged():
    """The squared-distance shortcut decides as hypot does, also next to aim_radius.

    The compiled blend (d < aim_radius) differs from plain Python in the last bit at
    times, before this change as after it (LLVM's contraction of a * b + c)."""
    rng = np.random.default_rng(5)
    for r in (0.0, 0.01, 1.0, 1e-160, 1e3):
        for scale in (1.0 - 1e-7, 1.0 - 1e-15, 1.0, 1.0 + 1e-15, 1.0 + 1e-7, 3.0, 1e-3):
            for _ in range(40):
                ang, th_r = rng.uniform(-math.pi, math.pi, 2)
                x, y = rng.normal(0, 5, 2)
                px, py = x + r * scale * math.cos(ang), y + r * scale * math.sin(ang)
                d = math.hypot(px - x, py - y)
                aim = math.atan2(py - y, px - x)
                want = aim if d >= r else th_r + (d / r) * wrap_angle(aim - th_r)
                assert desired_orientation.py_func(INTERCEPTION, x, y, 0.0, 0.0, th_r, px, py,
                                                   r) == want, (r, scale)
                got = desired_orientation(INTERCEPTION, x, y, 0.0, 0.0, th_r, px, py, r)
                if d >= r:  # the branch the shortcut takes: the aim itself, exactly
                    assert got == aim, (r, scale)
                else:  # the blend (unchanged): compiled, it may differ in the last bit
                    assert abs(got - want) <= 1e-15 * (1.0 + abs(want)), (r, scale)


@pytest.mark.parametrize('over', [{}, {'sensing.noise_xy': 0.01, 'plant.delay': 0.002},
                                  {'plant.model': 'velocity_lag'}])
def test_batch_rollout_unlimited_and_cost_variants_equal_the_generic_loop(paper, over):
    cfg = paper.replace(**over)
    vec = sim.batch_vectors(cfg, ('g1', 'g2'), [[13.0, 32.0], [20.0, 40.0], [5.0, 60.0]])
    tm = Timing.of(cfg.scenario)
    for record in (True, False):
        variant = rollout.variant_of(vec, record, 'all')
        assert variant.limits == 0 and variant.record == int(record)
        outs = []
        for v in (variant, rollout.GENERIC):
            args = sim.batch_arguments(vec, tm, record)
            rollout.run_batch(v, args, 1)
            outs.append(list(args[10]) + [args[11]])
        for a, b in zip(*outs):
            np.testing.assert_array_equal(a, b)

"""The steady-error term (core.steady_error, issue 22 item 3): hand-derived steps, the
anti-windup, and a driver whose static gains are 50 % off (0.5 and 1.5) on the profile's
circle, which the term makes the controller track where the law alone does not."""
import math

import numpy as np
import pytest

from diffbot_interception.core.controllers import pack_controller, pack_limits, safe_command
from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.core.steady_error import I_LIMITED, I_T, I_X, steady_error, steady_error_state

TERM = {'controller.ki_v': 2.0, 'controller.ki_w': 4.0, 'controller.ki_y': 1.0}


def test_one_step_integrates_the_errors_and_adds_the_gains_times_the_integrals():
    cp = pack_controller(load_config(None, TERM))
    st = steady_error_state()
    dv, dw = steady_error(0.1, 0.02, -0.05, 0.5, cp, st, 0)
    assert st[I_X] == pytest.approx(0.05) and st[I_T] == pytest.approx((-0.05 + 0.02) * 0.5)
    assert (dv, dw) == pytest.approx((2.0 * 0.05, 4.0 * -0.015))


def test_no_integration_while_limited_and_the_clamp_bounds_what_it_adds():
    cp = pack_controller(load_config(None, {**TERM, 'controller.i_max_v': 0.1}))
    st = steady_error_state()
    st[I_LIMITED] = 1.0
    assert steady_error(1.0, 1.0, 1.0, 1.0, cp, st, 0) == (0.0, 0.0)  # conditional integration
    st[I_LIMITED] = 0.0
    for _ in range(100):
        dv, _ = steady_error(1.0, 0.0, 0.0, 1.0, cp, st, 0)
    assert dv == pytest.approx(0.1)  # clamped at i_max_v: the integral does not wind up


def test_safe_command_marks_a_limited_step():
    cfg = load_config(None, {**TERM, 'limits.v_max': 0.1})
    st = steady_error_state()
    v, _, _, _, limited = safe_command(0.0, (1.0, 0.0, 0.0), (1.0, 0.0), (0.0, 0.0), 0.01,
                                       pack_controller(cfg), pack_limits(cfg.limits), st)
    assert limited and v == pytest.approx(0.1) and st[I_LIMITED] == 1.0


def _steady_error(gain, term):
    """The profile's circle at 0.3 m/s, a driver achieving ``gain`` of each command (the
    controller is not told), limits the doubled command fits in: the largest position error
    over the second half of 30 s."""
    cfg = load_config('config/real_robot.yaml', {
        'plant.model': 'velocity_lag', 'plant.tau_v': 0.1, 'plant.tau_w': 0.1, 'plant.k_v': gain,
        'plant.k_w': gain, 'scenario.duration': 30.0, 'scenario.lag_slow': 0.0,
        'limits.v_max': 1.0, 'limits.w_max': 3.0, **(TERM if term else {})})
    res = simulate(cfg)
    half = res.state.shape[1] // 2
    return float(np.hypot(*(res.ref[half:, :2] - res.state[0, half:, :2]).T).max())


@pytest.mark.parametrize('gain', [0.5, 1.5])
def test_a_gain_50_percent_off_leaves_an_error_that_the_term_removes(gain):
    without, with_term = _steady_error(gain, False), _steady_error(gain, True)
    assert without > 0.02, f'the law alone already tracks ({without:.4f} m): nothing to remove'
    assert with_term < 0.1 * without, (without, with_term)
    assert math.isfinite(with_term)


def test_the_nodes_cleanup_and_a_new_plan_reset_the_term():
    """nodes/tracking_input.py: the integrals start again on a managed node's cleanup and on
    a new plan, not on the same plan latched again with its epoch moved (time scaling)."""
    from types import SimpleNamespace

    from diffbot_interception.nodes.tracking_input import TrackingInput, TrackingInputs
    owner = SimpleNamespace(integ=steady_error_state())
    owner.integ[I_X] = 1.0
    inputs = TrackingInputs.__new__(TrackingInputs)
    inputs.owner, inputs.pairs, inputs.gates = owner, None, {}
    inputs.clear()
    assert owner.integ[I_X] == 0.0
    law = SimpleNamespace(tp=None, integ=steady_error_state(), epoch_ns=None)
    tp = np.arange(5.0)
    TrackingInput.on_plan(law, tp, 1)
    law.integ[I_X] = 1.0
    TrackingInput.on_plan(law, tp.copy(), 2)  # the same plan, its epoch moved
    assert law.integ[I_X] == 1.0 and law.epoch_ns == 2
    TrackingInput.on_plan(law, tp + 1.0, 3)  # a new plan
    assert law.integ[I_X] == 0.0

"""Where the error transform's trajectory prediction takes the future from (core.plan_prediction)."""
import numpy as np

from diffbot_interception.core.plan_prediction import PLAN_WAIT, PlanPrediction
from diffbot_interception.core.transform import (
    INTERCEPTION,
    LINE_OF_SIGHT,
    PREDICTION,
    STRATEGY_CODE,
    TANGENT,
    TRAJECTORY,
)


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def _sp(code=INTERCEPTION, prediction=TRAJECTORY):
    sp = np.zeros(4)
    sp[STRATEGY_CODE], sp[PREDICTION] = code, prediction
    return sp


def test_lockstep_holds_samples_until_the_plan_comes():
    clock, sp = Clock(), _sp()
    plan = PlanPrediction(sp, 7, lockstep=True, monotonic=clock)
    assert plan.epoch_ns == 7 and not plan.tp.any()
    assert plan.sample(sp, 1, 'a') == ([], False) and plan.sample(sp, 2, 'b') == ([], False)
    tp = np.arange(5.0)
    assert plan.take(sp, tp, 40) and sp[PREDICTION] == TRAJECTORY
    assert plan.tp is tp and plan.epoch_ns == 40
    assert plan.release() == [(1, 'a'), (2, 'b')] and plan.release() == []
    assert plan.sample(sp, 3, 'c') == ([(3, 'c')], False)
    assert not plan.take(sp, tp, 41)  # a later plan: prediction had started already


def test_lockstep_falls_back_to_the_tangent_after_the_wait_then_resumes():
    clock, sp = Clock(), _sp()
    plan = PlanPrediction(sp, 0, lockstep=True, monotonic=clock)
    assert plan.sample(sp, 1, 'a') == ([], False)
    clock.now += PLAN_WAIT
    assert plan.sample(sp, 2, 'b') == ([(1, 'a'), (2, 'b')], True) and sp[PREDICTION] == TANGENT
    assert plan.sample(sp, 3, 'c') == ([(3, 'c')], False)  # the fallback is said once
    assert plan.take(sp, np.ones(3), 5) and sp[PREDICTION] == TRAJECTORY


def test_realtime_never_waits_and_other_strategies_need_no_plan():
    sp = _sp()
    assert PlanPrediction(sp, 0, lockstep=False).sample(sp, 1, 'a') == ([(1, 'a')], True)
    assert sp[PREDICTION] == TANGENT
    for sp in (_sp(LINE_OF_SIGHT), _sp(prediction=TANGENT)):
        plan = PlanPrediction(sp, 0, lockstep=True, monotonic=Clock())
        assert plan.sample(sp, 1, 'a') == ([(1, 'a')], False)
        assert not plan.take(sp, np.ones(3), 5)
        assert sp[PREDICTION] == (TANGENT if sp[STRATEGY_CODE] == INTERCEPTION else TRAJECTORY)


def test_a_held_sample_goes_when_the_wait_ends_without_a_next_one():
    """lockstep: the plant sends the next step only once this one is answered, so the
    node's timer polls overdue(): nothing while it waits, the held samples after."""
    clock, sp = Clock(), _sp()
    plan = PlanPrediction(sp, 0, lockstep=True, monotonic=clock)
    assert plan.overdue(sp) == ([], False)  # nothing held
    assert plan.sample(sp, 1, 'a') == ([], False)
    clock.now += PLAN_WAIT / 2
    assert plan.overdue(sp) == ([], False) and sp[PREDICTION] == TRAJECTORY
    clock.now += PLAN_WAIT / 2
    assert plan.overdue(sp) == ([(1, 'a')], True) and sp[PREDICTION] == TANGENT
    assert plan.overdue(sp) == ([], False) and plan.sample(sp, 2, 'b') == ([(2, 'b')], False)


def test_samples_held_when_the_plan_comes_are_not_released_twice():
    clock, sp = Clock(), _sp()
    plan = PlanPrediction(sp, 0, lockstep=True, monotonic=clock)
    plan.sample(sp, 1, 'a')
    plan.take(sp, np.ones(3), 5)
    assert plan.release() == [(1, 'a')] and plan.overdue(sp) == ([], False)

"""Where the error transform's trajectory prediction takes the reference's future from.

``strategy.prediction: trajectory`` takes the future p_r(t + T_h) from the reference
source's latched plan (the trajectory ``tp`` the reference node follows, whatever it is:
curve, path, anchored, and its epoch: the stamp of its t = 0), never from the error
transform's own parameters.  A reference stream without a plan (another node's) has no
known future: the prediction is then along the tangent (``sp[PREDICTION] = TANGENT``)
until a plan comes.  lockstep waits up to :data:`PLAN_WAIT` (steady clock) for the plan
before it falls back, holding its samples meanwhile; those are then computed as they are
(at the next sample or when the node's timer polls :meth:`PlanPrediction.overdue`).
:class:`PlanPrediction` keeps the plan and makes these decisions; the node
(:mod:`diffbot_interception.nodes.error_transform_node`) says them in its log.
"""
import time

import numpy as np

from diffbot_interception.core.trajectories import PATH_START
from diffbot_interception.core.transform import INTERCEPTION, PREDICTION, STRATEGY_CODE, TANGENT, TRAJECTORY

PLAN_WAIT = 2.0  #: [s] (steady clock) lockstep: how long trajectory prediction waits for a plan


class PlanPrediction:
    """The plan of the strategy ``sp`` (:func:`.transform.pack_strategy`) and its samples
    waiting for it.

    Parameters
    ----------
    sp : ndarray
        The node's strategy vector at the start; each call takes the one in force, whose
        ``PREDICTION`` it sets (to the tangent on a fallback, back to the trajectory when a
        plan comes).
    epoch_ns : int
        Stamp of t = 0 [ns] until a plan says otherwise.
    lockstep : bool
        Whether samples wait up to :data:`PLAN_WAIT` for a plan.
    monotonic : callable
        The steady clock [s] the wait runs on.

    Attributes
    ----------
    tp : ndarray
        The plan's trajectory (zeros before one comes); ``epoch_ns`` its t = 0 [ns].
    """

    def __init__(self, sp, epoch_ns: int, lockstep: bool, monotonic=time.monotonic):
        self.needs_plan = sp[STRATEGY_CODE] == INTERCEPTION and sp[PREDICTION] == TRAJECTORY
        self.tp, self.epoch_ns = np.zeros(PATH_START), epoch_ns  # no plan yet
        self.has_plan = False
        self.held = []  # lockstep: (stamp, sample) waiting for the plan
        self.lockstep, self.monotonic = lockstep, monotonic
        self.started = monotonic()

    def take(self, sp, tp, epoch_ns: int) -> bool:
        """A plan (``tp``, ``epoch_ns``) came; True if trajectory prediction starts with it
        (it needs one, and had none: a fallback to the tangent ends here)."""
        self.tp, self.epoch_ns = tp, epoch_ns
        starts = self.needs_plan and not self.has_plan
        if starts:
            sp[PREDICTION] = TRAJECTORY
        self.has_plan = True
        return starts

    def release(self) -> list:
        """The held samples ``[(stamp, sample)]``, oldest first; none are held after."""
        held, self.held = self.held, []
        return held

    def _waits(self, sp) -> tuple:
        """(waits, falls back): True while trajectory prediction should still wait for a
        plan (lockstep); falls back (sets the tangent in ``sp``) once it waited in vain."""
        if not self.needs_plan or self.has_plan or sp[PREDICTION] == TANGENT:
            return False, False
        if self.lockstep and self.monotonic() - self.started < PLAN_WAIT:
            return True, False
        sp[PREDICTION] = TANGENT
        return False, True

    def overdue(self, sp) -> tuple:
        """Polled once the wait may have ended: (the held samples to compute now, True if
        prediction just fell back to the tangent); nothing while it still waits.  In
        lockstep the next sample waits for this one's answer, so a held sample must not
        wait for it."""
        if not self.held:
            return [], False
        waits, falls_back = self._waits(sp)
        return ([], falls_back) if waits else (self.release(), falls_back)

    def sample(self, sp, t_ns: int, sample) -> tuple:
        """A sample of stamp ``t_ns`` [ns]: (the samples to compute now ``[(stamp, sample)]``,
        True if prediction just fell back to the tangent).  While it waits for a plan the
        sample is held; after, those held (waited in vain: tangent prediction) come first."""
        waits, falls_back = self._waits(sp)
        if waits:
            self.held.append((t_ns, sample))
            return [], falls_back
        return self.release() + [(t_ns, sample)], falls_back

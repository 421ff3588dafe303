"""lockstep with ``scenario.lag_slow`` > 0: the reference of each step from that step's odometry.

The offline simulator scales the reference's time per control step with the step's
odometry (:func:`..core.time_scaling.scaled_reference`); to equal it, the reference node
answers step k once /odom of step k has come (not ahead of need on the /clock tick, as it
does on the clock), with the same kernel: tau_k and rate r_k from the previous step's, the
reference p_r(tau_k) with its twist times r_k.  A re-sent step gets the same answer.  The
plan is latched again with its moved epoch (:class:`..core.time_scaling.TimeScaling`'s
rule), as in realtime, for the readers of the reference's future.
"""
from __future__ import annotations

from diffbot_interception.core.time_scaling import scaled_reference
from diffbot_interception.core.timebase import ns
from diffbot_interception.wire.messages import plan_bytes

#: answers kept for re-sent steps
KEPT = 4


class LockstepScaling:
    """Step k's scaled reference, from the odometry of step k (module docstring)."""

    def __init__(self, scenario):
        self.dt_ns = ns(scenario.dt_control)
        self.dt = self.dt_ns * 1e-9  # as the simulator's loop has it
        self.lag_slow, self.lag_stop = scenario.lag_slow, scenario.lag_stop
        self.tau, self.rate, self.step = 0.0, 1.0, -1
        self.answers: dict = {}   # stamp [ns] -> (x, y, th, v, w)

    def restart(self) -> None:
        """A new reference (a replan) goes on at full speed from its time tau (the reference's
        time, which a replanned path is timed in)."""
        self.rate = 1.0
        self.answers.clear()

    def answer(self, t_ns: int, xy, tp):
        """(x, y, th, v, w) of the step stamped ``t_ns`` [ns] from the robot at ``xy`` [m];
        None for a step older than the last one answered (nothing to send)."""
        if t_ns in self.answers:
            return self.answers[t_ns]
        k = t_ns // self.dt_ns
        if k < self.step:
            return None
        if self.step < 0:  # the first answer: tau_k = the clock's time (0 at step 0)
            tau, rate, steps = (k - 1) * self.dt, 1.0, 1
        else:
            tau, rate, steps = self.tau, self.rate, k - self.step
        for _ in range(steps - 1):  # steps never answered (none in a lockstep run): at the rate
            tau += rate * self.dt
        self.tau, self.rate, x, y, th, v, w = scaled_reference(
            k, tau, rate, self.dt, tp, float(xy[0]), float(xy[1]), self.lag_slow, self.lag_stop)
        self.step = k
        self.answers[t_ns] = (x, y, th, v, w)
        for old in sorted(self.answers)[:-KEPT]:
            del self.answers[old]
        return self.answers[t_ns]

    def shift_ns(self, t_ns: int, epoch_ns: int) -> int:
        """The epoch shift [ns] at step ``t_ns``: the clock's time since ``epoch_ns`` minus tau."""
        return (t_ns - epoch_ns) - ns(self.tau)

    def answer_latest(self, node) -> None:
        """Publish the reference node ``node``'s answer to its latest /odom's step, and its
        plan again when the epoch moved (TimeScaling's rule)."""
        if node.ref is None or node.odom is None:
            return
        t_ns, pose = node.odom
        state = self.answer(t_ns, pose[:2], node.ref.tp)
        if state is None:
            return
        scaling = node.time.scaling
        scaling.shift_ns, scaling.rate = self.shift_ns(t_ns, node.time.epoch_ns), self.rate
        if scaling.replan_due(t_ns):
            node.plan_pub.publish(plan_bytes(node.ref.tp, node.time.plan_epoch()))
        node.send(t_ns, *state)

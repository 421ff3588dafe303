"""The reference node's time: its epoch and, in realtime, its time scaling.

:class:`ReferenceTime` owns the stamp [ns] of the reference's t = 0 (``epoch_ns``) and the
:class:`..core.time_scaling.TimeScaling` of a realtime run with ``scenario.lag_slow`` > 0
(lockstep scales each step as the simulator does, :mod:`.lockstep_scaling`, and sets the
shift here for the plan's epoch).
``of(t_ns)`` is the reference's (warped) time at a stamp, what its pose, the replans and
the goal are evaluated at; ``elapsed(t_ns)`` the clock's, what navigations are logged in;
``plan_epoch()`` the epoch the latched /reference_plan carries, moved by the scaling, so
that its readers evaluate the future at the warped time too.
"""
from diffbot_interception.core.time_scaling import TimeScaling
from diffbot_interception.core.timebase import seconds
from diffbot_interception.core.trajectories import reference_state


class ReferenceTime:
    """The epoch [ns] and time scaling of ``node``'s reference (module docstring)."""

    def __init__(self, node, epoch_ns: int, lockstep: bool):
        sc = node.cfg.scenario
        self.epoch_ns = epoch_ns
        # lockstep scales per step (:mod:`.lockstep_scaling`) and only moves the plan's epoch here
        self.scaling = TimeScaling(0.0 if lockstep else sc.lag_slow, sc.lag_stop)

    def of(self, t_ns: int) -> float:
        """The reference's time [s] at stamp ``t_ns`` [ns]."""
        return seconds(t_ns - self.epoch_ns - self.scaling.shift_ns)

    def elapsed(self, t_ns: int) -> float:
        """The clock's time [s] since the epoch at stamp ``t_ns`` [ns] (not warped)."""
        return seconds(t_ns - self.epoch_ns)

    def plan_epoch(self) -> int:
        """The epoch [ns] /reference_plan carries: its t = 0 moved by the scaling."""
        return self.epoch_ns + self.scaling.shift_ns

    def latched(self, plan_epoch: int) -> None:
        """A plan with epoch ``plan_epoch`` [ns] was latched (a new reference's, perhaps
        prepared while the scaling moved on: :meth:`step` then latches it again)."""
        self.scaling.published_shift_ns = plan_epoch - self.epoch_ns

    def twist(self, v: float, w: float) -> tuple:
        """The reference's real motion: its twist at the rate of its time (one while off)."""
        return v * self.scaling.rate, w * self.scaling.rate

    def step(self, now_ns: int, odom, tp) -> tuple:
        """Scale the time to ``now_ns`` [ns] by the robot's lag (``odom``: (stamp, pose) or
        None) behind the trajectory ``tp``; returns (True when the plan is to be latched
        again, never while the scaling is off; the reference's state at ``now_ns``, from
        :func:`..core.trajectories.reference_state`, evaluated once for the lag and the
        message)."""
        robot = None if odom is None else odom[1][:2]
        return self.scaling.step(now_ns, robot, lambda t: reference_state(tp, self.of(t)))

"""Time scaling of the reference: a robot held back is waited for (issue 21 item 4).

A reference that is a function of the clock runs on while the robot is blocked; when the
robot is let go it is far behind and cuts across the curve to catch up.  Here the
reference's own time tau advances at a rate r in [0, 1] set by how far it leads the robot
along its own heading:

.. math:: \\ell = (p_r - p) \\cdot (\\cos\\theta_r, \\sin\\theta_r), \\qquad
          r(\\ell) = \\mathrm{clip}\\Big(1 - \\frac{\\ell - \\ell_s}{\\ell_w - \\ell_s}, 0, 1\\Big),
          \\qquad \\dot\\tau = r

with l_s = ``scenario.lag_slow`` (full speed below it) and l_w = ``scenario.lag_stop``
(the reference waits there).  The reference published is p_r(tau) with its twist scaled by
r (its real motion).  tau is kept as the shift s = (t - t_epoch) - tau [ns] of the
reference's epoch, so everything that evaluates the reference's future from the latched
/reference_plan (the interception aim p_r(tau + T_h), HPTC's time, the goal) does so at the
warped time with no change of its own: the reference node republishes the plan with the
moved epoch.

Why this rule (README "Standing controller"): the speed of the reference changes
continuously with the lag (no jump, as stop-and-go would give); a held robot finds the
reference waiting at most l_w ahead, on the path; and as long as the reference's speed
falls with the lag at least as fast as the controller's feedback rises with it
(v_d / (l_w - l_s) >= the feedback gain on x_e), the command after a release does not
exceed the nominal speed by more than that gain times l_s.  A projection of the robot onto
the path (time = the nearest point's) was not chosen: a closed curve has several nearest
points, and the robot's noise would move the reference backwards.

Realtime runs the rule on the wall clock (:class:`TimeScaling`: the shift in ns, the rate
from the latest odometry at each publish tick).  The offline simulator and lockstep run it
per control step k with the step's odometry (:func:`scaled_reference`, one kernel for both):

.. math:: \\tau_0 = 0, \\quad \\tau_k = \\tau_{k-1} + r_{k-1}\\,\\Delta t, \\quad
          r_k = r(\\ell(\\hat p_k, p_r(\\tau_k)))

and the reference of step k is p_r(tau_k) with its twist times r_k.  ``lag_slow`` 0 (the
paper's scenario) compiles the rule out of the simulator: its numbers do not change.
"""
import math

import numpy as np

from diffbot_interception.core._jit import kernel
from diffbot_interception.core.trajectories import reference_state

#: slots of the time-scaling parameters in the simulator's strategy vector SP, after
#: core.transform's four (core.packing appends :func:`pack_time_scaling`)
SP_LAG_SLOW, SP_LAG_STOP = 4, 5

#: [ns] least move of the epoch that republishes the plan, and [ns] the least time between
#: two such republishes while the rate is below one (the final epoch is always published)
PLAN_SHIFT_NS, PLAN_EVERY_NS = 1_000_000, 100_000_000


def pack_time_scaling(scenario) -> np.ndarray:
    """[lag_slow, lag_stop] [m] of ``cfg.scenario`` (the SP slots above)."""
    return np.array([scenario.lag_slow, scenario.lag_stop], dtype=np.float64)


@kernel
def along_lag(x, y, x_r, y_r, th_r) -> float:
    """How far [m] the reference at (x_r, y_r) heading th_r leads the robot at (x, y)
    along its heading (negative: the robot is ahead)."""
    return (x_r - x) * math.cos(th_r) + (y_r - y) * math.sin(th_r)


@kernel
def progress_rate(lag, lag_slow, lag_stop) -> float:
    """The rate r in [0, 1] of the reference's time at lead ``lag`` [m] (module docstring)."""
    if lag <= lag_slow:
        return 1.0
    if lag >= lag_stop:
        return 0.0
    return 1.0 - (lag - lag_slow) / (lag_stop - lag_slow)


@kernel
def scaled_reference(k, tau, rate, dt, tp, x, y, lag_slow, lag_stop):
    """Control step k of the offline rule (module docstring): from the previous step's
    (tau [s], rate) and the step's odometry position (x, y) [m], the step's
    (tau_k [s], r_k, x_r [m], y_r [m], theta_r [rad], v_r [m/s], w_r [rad/s]), the twist
    times r_k; dt [s] the control period, tp the trajectory (core.trajectories)."""
    tau = tau + rate * dt if k > 0 else 0.0
    ref = reference_state(tp, tau)
    r = progress_rate(along_lag(x, y, ref[0], ref[1], ref[2]), lag_slow, lag_stop)
    return tau, r, ref[0], ref[1], ref[2], ref[3] * r, ref[4] * r


class TimeScaling:
    """The reference's warped time: the epoch shift [ns] and the rate now.

    The reference's time tau after ``elapsed_ns`` of the clock from its epoch is
    ``elapsed_ns - shift_ns``.  Off (``lag_slow`` 0, :attr:`on` False) :meth:`step` leaves
    the rate at one and the shift at zero.

    Parameters
    ----------
    lag_slow, lag_stop : float
        [m] ``scenario.lag_slow`` and ``scenario.lag_stop``.
    """

    def __init__(self, lag_slow: float, lag_stop: float):
        self.lag_slow, self.lag_stop = lag_slow, lag_stop
        self.shift_ns, self.rate, self.last_ns = 0, 1.0, None
        self.published_shift_ns, self.published_ns = 0, None

    @property
    def on(self) -> bool:
        """Whether the time is scaled at all (``lag_slow`` > 0)."""
        return self.lag_slow > 0.0

    def restart(self) -> None:
        """A new reference starts at full speed from the next :meth:`step` (the time while
        none was followed, idle, is not scaled)."""
        self.rate, self.last_ns = 1.0, None

    def step(self, now_ns: int, robot_xy, state_at) -> tuple:
        """:meth:`advance` to ``now_ns`` [ns], then :meth:`set_rate` from the robot's position
        (None: no odometry yet, the rate stays) and ``state_at(now_ns)``, the reference's state
        at the warped time (x [m], y [m], theta [rad] first), evaluated once here; returns
        (:meth:`replan_due`, False while off; that state, for the caller to publish)."""
        if not self.on:
            return False, state_at(now_ns)
        self.advance(now_ns)
        state = state_at(now_ns)
        if robot_xy is not None:
            self.set_rate(robot_xy, state[:3])
        return self.replan_due(now_ns), state

    def advance(self, now_ns: int) -> None:
        """Advance to ``now_ns`` [ns] at the rate in force since the last call."""
        if self.last_ns is not None and now_ns > self.last_ns:
            self.shift_ns += int(round((1.0 - self.rate) * (now_ns - self.last_ns)))
        self.last_ns = now_ns

    def set_rate(self, robot_xy, ref_pose) -> float:
        """The rate from now on, from the robot's position ``robot_xy`` [m] and the
        reference's pose (x [m], y [m], theta [rad]) at the present warped time."""
        lag = along_lag(robot_xy[0], robot_xy[1], *ref_pose)
        self.rate = progress_rate(lag, self.lag_slow, self.lag_stop)
        return self.rate

    def replan_due(self, now_ns: int) -> bool:
        """Whether the plan should be republished with the moved epoch now (the shift moved
        by PLAN_SHIFT_NS and PLAN_EVERY_NS have passed, or the reference is back at full
        speed); marks it published."""
        moved = abs(self.shift_ns - self.published_shift_ns) >= PLAN_SHIFT_NS
        settled = self.rate == 1.0 and self.shift_ns != self.published_shift_ns
        waited = self.published_ns is None or now_ns - self.published_ns >= PLAN_EVERY_NS
        if not (settled or (moved and waited)):
            return False
        self.published_shift_ns, self.published_ns = self.shift_ns, now_ns
        return True

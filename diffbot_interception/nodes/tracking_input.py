"""The controller node's inputs for a trajectory-tracking law (fosmc, hptc, kanayama).

A tracking law sees the tracking error (``/tracking_error``, geometry_msgs/PoseStamped in
``base_link``, from the error transform: the strategy applies there) and the reference's
feed-forward twist (``/reference``, nav_msgs/Odometry), paired by stamp in lockstep and gated
in realtime (:class:`.inputs.InputPolicy`, the tracking error triggering).  HPTC's time t is
the reference's own: since the stamp of t = 0 of the latched ``/reference_plan`` (see
reference_node), or, for a /reference stream without a plan, since its first message.
The law's packed vector is the node's ``cp`` (runtime changes land there, :mod:`.live_params`).
The steady-error term's integrals (:mod:`..core.steady_error`) are kept here, reset by a new
plan (a plan latched again with only its epoch moved, time scaling, is not new) and by a
managed node's cleanup.
:mod:`.follower` is the same interface for a path follower.
"""
from __future__ import annotations

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry

from diffbot_interception.core.controllers import safe_command
from diffbot_interception.core.followers.plan_path import same_plan
from diffbot_interception.core.steady_error import steady_error_state
from diffbot_interception.core.timebase import seconds
from diffbot_interception.nodes.inputs import InputPolicy, input_qos, qos_overrides
from diffbot_interception.wire.messages import posture, stamp_ns, twist_of


class TrackingInput:
    """A tracking law's inputs for the controller ``node`` (``self.inputs``, handing
    ``on_sample(t_ns, (error, reference))`` on) and its command."""

    events = ()  #: its own /diagnostics counters (none beyond the node's)
    ready = True  #: it can command from its first sample

    def __init__(self, node, on_sample):
        self.node, self.epoch_ns = node, None  # the reference's t = 0 [ns]
        self.tp, self.integ = None, steady_error_state()
        qos, over = input_qos(node.cfg.ros.mode == 'lockstep'), qos_overrides()
        node.subscription(PoseStamped, 'tracking_error', self._on_error, qos, qos_overriding_options=over)
        node.subscription(Odometry, 'reference', self._on_reference, qos, qos_overriding_options=over)
        self.inputs = TrackingInputs(self, node, ('error', 'reference'), 'error', on_sample)
        # load the compiled kernels (control law, limits) now, not on the first real sample
        safe_command(0.0, (0.1, 0.1, 0.1), (1.0, 0.0), (0.0, 0.0), 1e-3, node.cp, node.lp, steady_error_state())

    def on_plan(self, tp, epoch_ns: int) -> None:
        self.epoch_ns = epoch_ns
        if not same_plan(tp, self.tp):  # a new plan: the steady-error term starts again
            self.tp, self.integ = tp, steady_error_state()

    def reference_time(self, t_ns: int) -> float:
        """Scenario time t [s] of the reference (HPTC's time), see the module docstring."""
        return seconds(t_ns - (self.epoch_ns or 0))

    def _on_error(self, msg) -> None:
        self.inputs.offer('error', stamp_ns(msg.header.stamp), posture(msg))

    def _on_reference(self, msg) -> None:
        t_ns = stamp_ns(msg.header.stamp)
        if self.epoch_ns is None:  # no plan (yet): the stream's first stamp is its t = 0
            self.epoch_ns = t_ns
        self.inputs.offer('reference', t_ns, twist_of(msg.twist.twist))

    def command(self, t_ns, sample, prev, dt, lp) -> tuple:
        """:func:`..core.controllers.safe_command` of the sample (error, reference) of stamp
        ``t_ns`` [ns]: (v, w, guarded, nonfinite, saturated)."""
        return safe_command(self.reference_time(t_ns), *sample, prev, dt, self.node.cp, lp, self.integ)

    def values(self) -> dict:
        return {}


class TrackingInputs(InputPolicy):
    """The tracking law's inputs; forgetting them (cleanup, :mod:`.managed`) also resets the
    steady-error term (the robot may be elsewhere when the node is activated again)."""

    def __init__(self, owner: TrackingInput, *args):
        super().__init__(*args)
        self.owner = owner

    def clear(self) -> None:
        super().clear()
        self.owner.integ = steady_error_state()

"""The controller's realtime command clock: the time since its last command, and the
watchdog that sends zero while its inputs are stale.

Both run on the clock the input ages run on (:class:`.inputs.InputClock`: steady, or /clock
with ``use_sim_time``), so a step of the system clock neither trips nor disables them.

- :meth:`CommandClock.elapsed`: the acceleration limits use the measured time since the
  previous command, at most ``ros.input_timeout``.
- The watchdog (a timer of period STALE_PERIOD at least, realtime only): while the inputs are
  stale it sends zero, at most at 20 Hz, for at most ``ros.stale_zero_duration``, then
  nothing until fresh inputs return (as twist_mux and Nav2 do), so that teleop can take over.
"""
from __future__ import annotations

from rclpy.clock import Clock, ClockType

from diffbot_interception.nodes.inputs import uses_sim_time
from diffbot_interception.nodes.topics import WARN_PERIOD

STALE_PERIOD = 0.05  #: [s] watchdog period at least: zero at most at 20 Hz


class CommandClock:
    """Times [s] of ``node.inputs.clock.monotonic()``: the last command sent, the start of
    the current stale spell (None: none under way); ``send_zero()`` sends the watchdog's
    zero."""

    def __init__(self, node, send_zero):
        self.node, self.clock, self.send_zero = node, node.inputs.clock, send_zero
        self.sent_at = self.stale_since = None
        if node.cfg.ros.mode != 'lockstep':  # the watchdog on the clock the ages run on
            node.create_timer(max(node.cfg.scenario.dt_control, STALE_PERIOD), self._on_timer, clock=None
                              if uses_sim_time(node) else Clock(clock_type=ClockType.STEADY_TIME))

    def sent(self) -> None:
        """A command (fresh or zero) was published now."""
        self.sent_at = self.clock.monotonic()

    def commanded(self) -> None:
        """A command was computed from fresh inputs: the stale spell, if any, is over."""
        self.stale_since = None

    def elapsed(self, dt: float, timeout: float) -> float:
        """Seconds [s] since the previous command, at most ``timeout``; ``dt`` before any."""
        if self.sent_at is None:
            return dt
        return min(self.clock.monotonic() - self.sent_at, timeout)

    def _on_timer(self) -> None:
        """Watchdog: zero while the inputs are stale, for at most ros.stale_zero_duration."""
        node, ros = self.node, self.node.cfg.ros
        if node.inputs.fresh():
            return
        now, limit = self.clock.monotonic(), ros.stale_zero_duration
        if self.stale_since is None:
            self.stale_since = now
        if now - self.stale_since > limit:
            return  # silent until fresh inputs return: another source may drive
        if node.inputs.latest(node.inputs.trigger) is not None:
            node.get_logger().warn(f'inputs older than {ros.input_timeout} s: zero '
                                   f'command (for at most {limit:g} s)',
                                   throttle_duration_sec=WARN_PERIOD)
        self.send_zero()

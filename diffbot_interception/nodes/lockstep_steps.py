"""How the reference and the controller meet the plant's lockstep steps (no ROS here).

- :class:`TickSchedule`: the stamps the reference node publishes on a /clock tick t_k: the
  reference of t_k and, ahead of need, of t_k+1; until there is a reference (a path to wait
  for) the tick is kept and answered once it comes.
- :class:`StepAnswers`: the controller's answers by stamp.  Each step's stamp is answered
  once, with one computation; a re-sent step gets the same answer again if TwistStamped
  (the plant tells steps apart by stamp), or if Twist only while the answer may not have
  reached the plant (a Twist has no stamp: a repeat would be taken for the next step's
  command).
"""
from __future__ import annotations

ANSWERS_KEPT = 16  #: answered steps remembered for re-sends


class TickSchedule:
    """The stamps [ns] to publish for each /clock tick, with steps of ``dt_ns`` [ns].

    ``sent_ns``: the latest stamp published ahead (-1 before the first tick); ``pending_ns``:
    a tick that came while there was no reference yet (a path to wait for), kept to be
    answered once one comes (None: none)."""

    def __init__(self, dt_ns: int):
        self.dt_ns, self.sent_ns, self.pending_ns = dt_ns, -1, None

    def now_ns(self) -> int:
        """The latest tick's stamp [ns], answered or kept (0 before any)."""
        return max(self.sent_ns, self.pending_ns or 0)

    def stamps(self, t_ns: int, ready: bool = True) -> tuple:
        """The stamps to publish, in order, for the tick ``t_ns`` [ns]; none, and the tick
        kept, if not ``ready`` (no reference yet)."""
        if not ready:
            self.pending_ns = t_ns
            return ()
        self.pending_ns = None
        if t_ns == self.sent_ns:  # the step published ahead: now publish the next one
            self.sent_ns += self.dt_ns
            return (self.sent_ns,)
        if t_ns > self.sent_ns:  # the first tick (or a jump ahead)
            self.sent_ns = t_ns + self.dt_ns
            return (t_ns, self.sent_ns)
        return (t_ns,)  # a re-sent step or a clock that went back: answer it as it is


class StepAnswers:
    """The controller's answers (v [m/s], w [rad/s]) by step stamp [ns] (see the module
    docstring); ``stamped``: the commands are TwistStamped; ``readers``: the subscribers an
    answer is delivered to (the plant, and a recorder)."""

    def __init__(self, stamped: bool, readers: int, kept: int = ANSWERS_KEPT):
        self.stamped, self.readers, self.kept = stamped, readers, kept
        self.answers, self.answered_ns = {}, -1  # stamp -> (v, w, delivered)

    def answer(self, t_ns: int, compute):
        """(v, w) to send for the step ``t_ns``: ``compute()`` once for a new step; for a
        re-sent one its answer again if the plant may need it; None: send nothing."""
        if t_ns in self.answers:
            v, w, delivered = self.answers[t_ns]
            return (v, w) if self.stamped or not delivered else None
        if t_ns < self.answered_ns:
            return None  # a step re-sent after the plant moved on: it has its command
        self.answered_ns = t_ns
        return compute()

    def keep(self, t_ns: int, v: float, w: float, subscribers: int) -> None:
        """Remember the answer sent for step ``t_ns`` while ``subscribers`` were matched."""
        self.answers[t_ns] = (v, w, subscribers >= self.readers)
        while len(self.answers) > self.kept:
            self.answers.pop(next(iter(self.answers)))

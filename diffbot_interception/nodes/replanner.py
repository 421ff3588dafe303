"""The reference node's replans, prepared on a worker thread while the old plan is followed.

Issue 21 item 7: a navigator sends a new path about once a second, often thousands of poses.
Timing it (core.reference.replan_reference) and building ``/reference_plan`` and
``/reference_path`` take 0.4 s for 2,000 poses and 1.5 s for 100,000 on a quiet machine;
on the node's executor (in the composed graph: everyone's) that delays commands by as much.
In realtime the reference node hands each new path to :class:`Replanner` instead: one worker
thread prepares it (the path kernels release the GIL), the node keeps publishing the old
reference, and at its next timer tick takes the prepared one (:meth:`take`), so the switch
happens on the node's own thread.  A path that arrives while another is prepared waits; only
the newest waiting one is kept (a navigator's newer plan replaces an older one), and it is
prepared from the reference in force once the one before is taken.  The worker runs at
niceness NICE.  Lockstep replans at once,
as before (the simulator's equality depends on it).
"""
from __future__ import annotations

import os
import threading

from diffbot_interception.core.paths.timed import PathError
from diffbot_interception.core.reference import replan_reference
from diffbot_interception.nodes.reference_paths import path_message
from diffbot_interception.wire.messages import plan_bytes

NICE = 10  #: the worker thread's niceness (Linux: per thread)


class Replanner:
    """``prepare(job) -> result`` runs on the worker (job: what :meth:`submit` got); an
    exception it raises is the result instead (the node logs a PathError, raises others).
    :meth:`take` gives each result once, on the
    caller's thread; :meth:`discard` forgets what is waiting or under way (the goal ended)."""

    def __init__(self, prepare, name: str = 'replanner'):
        self.prepare = prepare
        self.cv = threading.Condition()
        self.waiting = self.result = None
        self.busy, self.generation, self.closed = False, 0, False
        self.thread = threading.Thread(target=self._work, name=name, daemon=True)
        self.thread.start()

    def submit(self, *job) -> None:
        with self.cv:
            self.waiting = job
            self.cv.notify()

    def pending(self) -> bool:
        """A path is waiting, being prepared, or prepared and not taken."""
        with self.cv:
            return self.busy or self.waiting is not None or self.result is not None

    def take(self):
        """The prepared result (``prepare``'s return or the PathError), once; else None."""
        with self.cv:
            out, self.result = self.result, None
            if out is not None:
                self.cv.notify()   # the worker may go on with the next waiting path
            return out

    def discard(self) -> None:
        with self.cv:
            self.waiting = self.result = None
            self.generation += 1

    def close(self) -> None:
        with self.cv:
            self.closed = True
            self.cv.notify()

    def _work(self) -> None:
        try:   # the control path's threads (and processes) go first on a busy machine
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), NICE)
        except (AttributeError, OSError):
            pass
        while True:
            with self.cv:   # the next path, once the previous result has been taken
                self.cv.wait_for(lambda: self.closed or (self.waiting is not None and self.result is None))
                if self.closed:
                    return
                job, self.waiting, self.busy = self.waiting, None, True
                generation = self.generation
            try:
                out = self.prepare(job)
            except Exception as exc:  # noqa: BLE001 - handed to the node's thread, raised there
                out = exc
            with self.cv:
                self.busy = False
                if generation == self.generation:
                    self.result = out


def prepare(node, points, t_now: float, robot_xy, plan_epoch: int, elapsed: float) -> tuple:
    """The reference node's replan (on whichever thread) from the reference's time ``t_now``
    [s]: (ref, /reference_plan (with ``plan_epoch`` [ns], the scaled epoch when the path came)
    and /reference_path as CDR bytes, plan_epoch, ``elapsed`` (the clock's time [s] the path
    came at, for the navigation log), poses).  Raises PathError for a path it refuses."""
    try:
        ref = replan_reference(node.cfg, node.ref, points, t_now, robot_xy)
    except PathError as exc:
        raise PathError(f'path of {len(points)} poses refused: {exc}') from None
    plan = plan_bytes(ref.tp, plan_epoch)   # CDR bytes: 9 MB for 1 km in a few ms
    return (ref, plan,
            path_message(ref, node.cfg.scenario.duration, node.time.epoch_ns, node.cfg.ros.odom_frame),
            plan_epoch, elapsed, len(points))

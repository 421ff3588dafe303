"""One node on an executor of its own, spun by a thread of the composed process.

In a realtime composed graph (a standing controller with the simulated plant) the recorder
writes and compresses what it records in its callbacks: a navigator's 100,000-pose plan is
8 MB on ``plan`` and 9 MB on ``/reference_plan``, and on the one executor of the control
chain writing them held every command back by up to 260 ms (issue 21 item 7).  On a thread
of its own the recorder's Python work is interleaved with the chain's at the interpreter's
switch interval (5 ms), and zstd compresses without holding the GIL.  Lockstep keeps the one
executor: there every step waits for its chain anyway, and one thread is faster.

A callback that raises on the thread ends its spin; :attr:`SideSpin.error` holds the
exception for the composed process's loop, which ends the run naming the node, as it does
for the nodes on its own executor.
"""
from __future__ import annotations

import threading

import rclpy.task

from diffbot_interception.nodes.process import make_executor
from diffbot_interception.nodes.rt_sched import leave_realtime

SLICE = 0.05  # [s] the thread looks at its stop request this often (when idle)
JOIN = 2.0  # [s] at most this long to wait for the thread to end


class SideSpin:
    """``node`` on its own executor (:func:`.process.make_executor`), spun by a daemon thread.

    :meth:`start` starts the thread; :meth:`stop` asks it to end and waits (at most JOIN),
    after which :attr:`executor` may be spun from the caller's thread (the recorder's drain).
    """

    def __init__(self, node, name: str):
        self.node, self.name = node, name
        self.executor = make_executor()
        self.executor.add_node(node)
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f'spin-{name}', daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        leave_realtime()  # the recorder keeps normal scheduling (nodes/rt_sched.py)
        never = rclpy.task.Future()
        while not self._stop.is_set():
            try:
                self.executor.spin_until_future_complete(never, timeout_sec=SLICE)
            except BaseException as exc:  # noqa: BLE001 - handed to the composed loop
                self.error = exc
                return

    def stop(self) -> bool:
        """End the thread; True once it has ended (False: still in a callback after JOIN)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(JOIN)
        return not self._thread.is_alive()

    def spins(self, node) -> bool:
        """Whether ``node`` is on this executor."""
        return any(n is node for n in self.executor.get_nodes())

"""How a node runs as a process: discovery defaults, the executor, main().

Every node's ``main()`` is :func:`run_node` on its class; the composed process
(:mod:`.composed`) uses :func:`make_executor` and :func:`apply_discovery_defaults` too.
The node hooks it calls (``drain``, ``before_stop``, ``finished``, ``exit_code``,
``latest_stamps``, ``log_counts``) are declared on :class:`.base.GraphNode`.
"""
from __future__ import annotations

import gc
import os
import signal
import sys

import rclpy
from rclpy.signals import SignalHandlerOptions

from diffbot_interception.contract import ProgressWriter
from diffbot_interception.core.params import ConfigError
from diffbot_interception.nodes.lifeline import tie_to_supervisor
from diffbot_interception.nodes.rt_sched import apply_from_env

#: environment variable that picks the executor: 'events' (default) or 'single' (A/B runs)
EXECUTOR_VAR = 'DIFFBOT_EXECUTOR'


def make_executor():
    """rclpy's EventsExecutor where available (several times faster per callback).

    ``DIFFBOT_EXECUTOR=single`` picks rclpy's SingleThreadedExecutor instead (for
    comparisons; an unknown value is a one-line error).
    """
    choice = os.environ.get(EXECUTOR_VAR, 'events')
    if choice not in ('events', 'single'):
        raise ConfigError(f'{EXECUTOR_VAR}={choice!r}: allowed events, single')
    try:
        if choice == 'events':
            from rclpy.experimental import EventsExecutor
            return EventsExecutor()
    except ImportError:  # pragma: no cover - older rclpy
        pass
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor()


def apply_discovery_defaults() -> None:
    """The discovery defaults of every process of the graph (nodes, recorder, replay).

    Localhost-only discovery unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is set, so that
    nothing on the network can drive the robot by accident.  ``ROS_DOMAIN_ID`` is the
    user's (unset: ROS's default domain 0).
    """
    if not os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').strip():
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def run_node(factory, argv=None) -> int:
    """The main() of every node: localhost-only defaults, clean SIGINT/SIGTERM, exit codes.

    rclpy's own signal handler is replaced so that a node can act before the context
    goes down (the controller publishes a final zero command).  The node class may name
    its executor (``EXECUTOR``, default :func:`make_executor`), take what is still queued
    after the stop (``drain(executor)``) and finish its work (``on_shutdown()``).  Started
    by bringup, the node also stops when bringup dies (:mod:`.lifeline`) and reports its
    progress (:mod:`diffbot_interception.contract`).  Exit 0 on a clean stop or when the node reports
    ``finished`` (then its ``exit_code``, if it has one); 2 on a configuration error.
    """
    apply_discovery_defaults()
    apply_from_env()  # bringup's ros.rt_priority, before rclpy starts its threads
    rclpy.init(args=sys.argv if argv is None else argv,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = {'signal': None}

    def handler(signum, _frame):
        stop['signal'] = signum

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    watch = tie_to_supervisor()
    try:
        node = factory()
        executor = (getattr(factory, 'EXECUTOR', None) or make_executor)()
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    gc.freeze()  # what start-up built (modules, kernels, the node) is out of every collection
    progress = ProgressWriter.from_env(node.get_name())
    executor.add_node(node)
    try:
        while stop['signal'] is None and not node.finished:
            executor.spin_once(timeout_sec=0.05)
            if watch is not None and watch.lost():
                break
            if progress is not None and node.latest_stamps is not None:
                progress.maybe_write(node.latest_stamps)
        node.drain(executor)
    finally:
        node.before_stop()
        node.log_counts()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return node.exit_code

"""composed: the graph's nodes (and the recorder) in one process, on one executor.

The node classes are the very ones each process of ``bringup --processes`` runs; here
they share one rclpy context, one DDS participant and one executor (rclpy's
EventsExecutor where available, see :func:`.process.make_executor`), which saves the
per-message cost of crossing processes.  In realtime the recorder has an executor and a
thread of its own (:mod:`.side_spin`: what it writes and compresses does not hold the control
chain's commands back); lockstep keeps the one executor.  The ROS arguments after ``--ros-args``
(``--params-file``, ``-r`` remaps, ``-r __ns:=...``) apply to every node, as they do
when bringup passes them to every process.

Usage::

    python -m diffbot_interception.nodes.composed [--nodes reference,error_transform,...]
        [--record BAG_DIR] [--sim-time] --ros-args --params-file params.yaml [-r ...]

Exit codes, as the processes of the graph: 0 the plant finished the scenario or a
signal stopped the run; 1 a node failed (an exception in one of its callbacks, or it
stopped), the log names it; 2 a configuration error, naming the key.  Whatever ended
the run, the controller publishes its final zero and the recorder finalises the bag.
"""
from __future__ import annotations

import argparse
import gc
import importlib
import signal
import sys
import time
import traceback

import rclpy
import rclpy.task
import rclpy.utilities
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from diffbot_interception.contract import END_MARK, NODES, ProgressWriter
from diffbot_interception.contract import PERIOD as PROGRESS_PERIOD
from diffbot_interception.core.params import ConfigError
from diffbot_interception.foxglove import inprocess as foxglove_view
from diffbot_interception.nodes.lifeline import tie_to_supervisor
from diffbot_interception.nodes.process import apply_discovery_defaults, make_executor
from diffbot_interception.nodes.rt_sched import apply_from_env
from diffbot_interception.nodes.side_spin import SideSpin

SPIN_SLICE = 0.05  # [s] the loop looks at signals, a finished plant and stopped nodes this often
DRAIN_QUIET, DRAIN_LIMIT = 0.05, 0.5  # [s] the recorder drains until idle this long, at most


#: module and class of each node
CLASSES = {'recorder': ('recorder_node', 'RecorderNode'),
           'reference': ('reference_node', 'ReferenceNode'),
           'error_transform': ('error_transform_node', 'ErrorTransformNode'),
           'controller': ('controller_node', 'ControllerNode'),
           'plant': ('plant_node', 'PlantNode')}


def node_class(name: str):
    """The Node class of ``name`` ('recorder', 'plant', ...), imported on demand."""
    module, cls = CLASSES[name]
    return getattr(importlib.import_module(f'{__package__}.{module}'), cls)


def build_nodes(names, sim_time: bool, bag: str | None, topics=None) -> dict:
    """``{name: node}``: the recorder first (if ``bag``; recording ``topics``, or every topic
    it discovers), then ``names`` in order.

    ``sim_time``: every node but the plant and the recorder runs on /clock (lockstep),
    as bringup sets ``use_sim_time`` per process.  Raises ConfigError (bad parameters);
    nodes already built are destroyed first.
    """
    nodes = {}
    try:
        if bag is not None:
            own = [Parameter('bag_path', value=str(bag))]
            own += [Parameter('topics', value=list(topics))] if topics else []
            nodes['recorder'] = node_class('recorder')(parameter_overrides=own)
        for name in names:
            use = Parameter('use_sim_time', value=sim_time and name != 'plant')
            nodes[name] = node_class(name)(name, parameter_overrides=[use])
    except BaseException:
        for node in nodes.values():
            node.destroy_node()
        raise
    return nodes


def culprit(exc: BaseException, nodes: dict) -> str | None:
    """Name of the node whose method raised ``exc`` (the innermost one on its traceback)."""
    by_id = {id(node): name for name, node in nodes.items()}
    found = None
    for frame, _ in traceback.walk_tb(exc.__traceback__):
        owner = frame.f_locals.get('self')
        if id(owner) in by_id and owner is nodes[by_id[id(owner)]]:
            found = by_id[id(owner)]
    return found


def stopped(nodes: dict, executor, side: SideSpin | None = None) -> list[str]:
    """Nodes that no longer run: destroyed, or taken off the executor (or ``side``'s)."""
    spun = {id(n) for n in executor.get_nodes()}
    spun |= {id(n) for n in side.executor.get_nodes()} if side is not None else set()
    out = []
    for name, node in nodes.items():
        try:
            with node.handle:
                pass
        except Exception:  # noqa: BLE001 - rclpy's InvalidHandle: destroyed
            out.append(name)
            continue
        if id(node) not in spun:
            out.append(name)
    return out


def on_signal(stop: dict, signum: int) -> None:
    """Note the signal and halt the plant: in lockstep the chain of callbacks never idles,
    and rclpy's EventsExecutor only returns from a spin when it does."""
    stop['signal'] = signum
    for node in stop['nodes'].values():
        if hasattr(node, 'halted'):
            node.halted = True


def beat_progress(nodes: dict, host):
    """Each node's progress for bringup's stall watch (:mod:`diffbot_interception.contract`), written by a
    steady-clock timer on the executor: the EventsExecutor does not return from a spin
    while callbacks keep coming (a lockstep chain never idles), but its timers fire."""
    writers = {name: ProgressWriter.from_env(name) for name, node in nodes.items()
               if node.latest_stamps is not None}
    writers = {name: w for name, w in writers.items() if w is not None}
    if not writers:
        return None

    def write() -> None:
        for name, writer in writers.items():
            writer.maybe_write(nodes[name].latest_stamps)
    return host.create_timer(PROGRESS_PERIOD, write, clock=Clock(clock_type=ClockType.STEADY_TIME))


def spin(nodes: dict, executor, stop: dict, watch=None,
         side: SideSpin | None = None) -> tuple[int, str]:
    """Spin until a signal, a node's end of the run (the plant's scenario, a realtime
    reference at a path's goal), a failure or the loss of bringup (``watch``); returns
    (exit code, why).

    A callback that raises ends the spin naming its node (traceback to stderr); so does
    a node that stops (SystemExit in its callback, destroyed, or taken off the executor).
    Each node's progress goes where bringup's stall watch reads it (:mod:`diffbot_interception.contract`).
    ``side``: the recorder's own executor and thread (realtime), watched the same way.
    """
    never = rclpy.task.Future()  # spin_until_future_complete returns each SPIN_SLICE (if idle)
    beat_progress(nodes, next((n for n in nodes.values() if side is None or n is not side.node),
                              next(iter(nodes.values()))))
    while stop['signal'] is None:
        done = [name for name, node in nodes.items() if node.finished]
        if done:
            return 0, f'{done[0]} finished the scenario'
        if watch is not None and watch.lost():
            return 0, 'bringup is gone'
        try:
            executor.spin_until_future_complete(never, timeout_sec=SPIN_SLICE)
            if side is not None and side.error is not None:
                raise side.error
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - any node's end ends the run
            return failure(exc, nodes)
        gone = stopped(nodes, executor, side)
        if gone:
            return 1, f'node {gone[0]!r} stopped'
    return 0, f'stopped by signal {stop["signal"]}'


def failure(exc: BaseException, nodes: dict) -> tuple[int, str]:
    """(1, why) for the exception a node's callback raised (traceback to stderr)."""
    name = culprit(exc, nodes)
    who = f'node {name!r}' if name else 'a node (not identified)'
    if isinstance(exc, SystemExit):
        return 1, f'{who} stopped (SystemExit({exc.code!r}) in a callback)'
    traceback.print_exception(exc)
    return 1, f'{who} failed: {type(exc).__name__}: {exc}'


def _guarded(what: str, call) -> None:
    """Run one shutdown step; report its error and go on with the others."""
    try:
        call()
    except Exception as exc:  # noqa: BLE001 - the bag must still be finalised
        print(f'composed: {what} failed during shutdown: {type(exc).__name__}: {exc}',
              file=sys.stderr, flush=True)


def shut_down(nodes: dict, executor, side: SideSpin | None = None) -> None:
    """Stop as bringup stops processes: the nodes (the controller's final zero) first, then
    the recorder, which takes what is still queued and finalises the bag (``side``: its
    thread ends first, and the drain spins its executor here)."""
    recorder = nodes.get('recorder')
    others = [(n, node) for n, node in nodes.items() if node is not recorder]
    for name, node in others:
        _guarded(f'{name} shutdown', node.before_stop)
    for name, node in others:
        _guarded(f'{name} counts', node.log_counts)
        _guarded(f'removing {name}', lambda: executor.remove_node(node))  # noqa: B023 (called within this iteration)
        _guarded(f'destroying {name}', node.destroy_node)
    own = executor
    if side is not None:
        if not side.stop():
            print('composed: the recorder thread is still in a callback; finalising anyway',
                  file=sys.stderr, flush=True)
        own = side.executor
    if recorder is not None:
        _guarded('recorder drain', lambda: recorder.drain(own, DRAIN_QUIET, DRAIN_LIMIT))
        _guarded('closing the bag', recorder.close)
        _guarded('destroying recorder', recorder.destroy_node)
    _guarded('executor shutdown', executor.shutdown)
    if side is not None:
        _guarded('recorder executor shutdown', side.executor.shutdown)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='composed', description=__doc__.split('\n\n')[0])
    p.add_argument('--nodes', default=','.join(NODES),
                   help=f'comma-separated nodes to run (default: {",".join(NODES)})')
    p.add_argument('--record', metavar='BAG_DIR', help='also run the recorder into BAG_DIR')
    p.add_argument('--topics', default='', metavar='T1,T2',
                   help='topics the recorder records (default: every topic it discovers)')
    p.add_argument('--sim-time', action='store_true',
                   help='lockstep: every node but the plant and the recorder uses /clock')
    foxglove_view.add_arguments(p)  # --foxglove PORT: the live view on the recorder's stream
    return p


def main(argv=None) -> int:
    argv = sys.argv if argv is None else argv
    args = build_parser().parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    names = [n for n in args.nodes.split(',') if n]
    unknown = [n for n in names if n not in NODES]
    if unknown:
        print(f'composed: error: unknown node {unknown[0]!r}; allowed {", ".join(NODES)}',
              file=sys.stderr)
        return 2
    apply_discovery_defaults()
    apply_from_env()  # bringup's ros.rt_priority, before rclpy starts its threads
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = {'signal': None, 'nodes': {}}
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: on_signal(stop, signum))
    watch = tie_to_supervisor()  # started by bringup: end with it, however it died
    try:
        executor = make_executor()
        nodes = build_nodes(names, args.sim_time, args.record,
                            [t for t in args.topics.split(',') if t])
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    side = None
    if 'recorder' in nodes and not args.sim_time:  # realtime: the recorder on its own thread
        side = SideSpin(nodes['recorder'], 'recorder')
    for node in nodes.values():
        if side is None or node is not side.node:
            executor.add_node(node)
    stop['nodes'] = nodes
    gc.freeze()  # what start-up built is out of every collection (the loop's pauses)
    view = None  # --foxglove: the live view (a port that cannot be opened: exit 2)
    t0 = time.monotonic()
    try:  # the view's node on the recorder's executor, added before its thread spins it
        view = foxglove_view.start(nodes.get('recorder'), executor if side is None else side.executor, args)
        if side is not None:
            side.start()
        code, why = spin(nodes, executor, stop, watch, side)
    except SystemExit as exc:
        code, why = exc.code, 'the Foxglove view could not start'
    finally:
        shut_down(nodes, executor, side)
        if view is not None:
            view.close()
        rclpy.try_shutdown()
    print(f'{END_MARK}{why} after {time.monotonic() - t0:.2f} s', file=sys.stderr, flush=True)
    gc.freeze()  # the interpreter's exit then skips a last collection of every object (~0.5 s)
    return code


if __name__ == '__main__':
    sys.exit(main())

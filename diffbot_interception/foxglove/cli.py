"""``foxglove_live``: Serve a running ROS 2 graph (ours or any) to Foxglove over WebSocket.

Foxglove (app or web) opens ``ws://ADDRESS:PORT`` ("Open connection", Foxglove WebSocket);
the SDK's server speaks the protocol's ``foxglove.sdk.v1`` subprotocol.  Every topic of the
ROS domain whose message type is installed here is a channel; the nodes' parameters are
readable and settable (``/node.parameter``); with ``--sim-time`` ``/clock`` is the time.
Exit 0 on Ctrl-C / SIGTERM, 2 when the port cannot be opened or an option is wrong.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

PROG = 'foxglove_live'
DEFAULT_PORT = 8765
DEFAULT_ADDRESS = '127.0.0.1'
DEFAULT_NICE = 10
EPILOG = f'''examples:
  {PROG}                                  serve the graph on ws://127.0.0.1:{DEFAULT_PORT}
  {PROG} --sim-time                       a lockstep simulation: /clock is the time
  {PROG} --port 9000 --address 0.0.0.0    reachable from other machines (no authentication!)
  bringup --foxglove                             the same, started and stopped with the graph

ROS domain and discovery: ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE (default LOCALHOST).'''


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n\n')[0].split(': ', 1)[1],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=EPILOG)
    p.add_argument('--port', type=int, default=DEFAULT_PORT,
                   help=f'TCP port, 0-65535 (default {DEFAULT_PORT}; 0: any free one, printed)')
    p.add_argument('--address', default=DEFAULT_ADDRESS,
                   help=f'address to listen on (default {DEFAULT_ADDRESS}: this machine only, '
                        "as foxglove_bridge's address; 0.0.0.0 for every interface)")
    p.add_argument('--sim-time', action='store_true',
                   help='take the time from /clock (a lockstep simulation): the protocol\'s time '
                        'and every message\'s log time')
    p.add_argument('--nice', type=int, default=DEFAULT_NICE, metavar='N',
                   help=f'lower this process\'s CPU priority by N, 0-19 (default {DEFAULT_NICE}): '
                        'on a busy machine the view gives way to the graph first (it then drops '
                        'messages: its subscriptions are best effort)')
    p.add_argument('--scan-period', type=float, default=1.0, metavar='S',
                   help='look for new and vanished topics every S seconds (default 1)')
    return p


def parse(argv) -> argparse.Namespace:
    parser = build_parser()
    args = parser.parse_args(remove_ros_args(argv)[1:])
    if not 0 <= args.port <= 65535:
        parser.error(f'--port {args.port}: allowed 0-65535')
    if not 0 <= args.nice <= 19:
        parser.error(f'--nice {args.nice}: allowed 0-19')
    if not 0.05 <= args.scan_period <= 3600:
        parser.error(f'--scan-period {args.scan_period}: allowed 0.05-3600 s')
    return args


def start_server(args, bridge, listener, context):
    """The SDK's WebSocket server on ``args.address``/``port``, with the time capability for
    ``args.sim_time``; sets ``bridge.server`` and ``listener.server``.  A port that cannot be
    opened is one line on stderr and SystemExit(2)."""
    import foxglove
    caps = [foxglove.Capability.Parameters]
    caps += [foxglove.Capability.Time] if args.sim_time else []
    try:
        server = foxglove.start_server(name='diffbot_interception foxglove_live',
                                       host=args.address, port=args.port, capabilities=caps,
                                       server_listener=listener, supported_encodings=['cdr'],
                                       context=context)
    except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types
        print(f'{PROG}: error: cannot listen on {args.address}:{args.port}: {exc}; choose '
              'another port (--port, or bringup --foxglove PORT) or address', file=sys.stderr)
        raise SystemExit(2) from None
    bridge.server = listener.server = server
    return server


def listening(args, server) -> str:
    """The line that says where to connect (tests and users read the URL from it)."""
    return (f'{PROG}: listening on ws://{args.address}:{server.port} '
            f'({"sim time from /clock" if args.sim_time else "wall-clock time"}); in Foxglove: '
            f'Open connection, Foxglove WebSocket, ws://{args.address}:{server.port}')


def main(argv=None) -> int:
    argv = sys.argv if argv is None else [PROG, *argv]
    args = parse(argv)
    if args.nice:
        os.nice(args.nice)
    import foxglove

    from diffbot_interception.foxglove.bridge import Bridge, Listener
    from diffbot_interception.foxglove.params import ParameterGateway
    from diffbot_interception.nodes.lifeline import tie_to_supervisor
    from diffbot_interception.nodes.process import apply_discovery_defaults, make_executor
    apply_discovery_defaults()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = {'signal': None}
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _f: stop.update(signal=signum))
    watch = tie_to_supervisor()
    context = foxglove.Context()
    bridge = Bridge(context, args.sim_time, args.scan_period)
    helper = Node('foxglove_live_parameters')
    gateway = ParameterGateway(helper, skip={bridge.get_fully_qualified_name(),
                                             helper.get_fully_qualified_name()})
    listener = Listener(bridge, gateway)
    executor = make_executor()
    executor.add_node(bridge)
    server, cpu0 = None, time.process_time()
    try:
        server = start_server(args, bridge, listener, context)
        cpu0 = time.process_time()
        print(listening(args, server), flush=True)
        while stop['signal'] is None and not (watch is not None and watch.lost()):
            executor.spin_once(timeout_sec=0.05)
            bridge.serve_requests()
    except SystemExit as exc:
        return exc.code
    finally:
        gateway.closing.set()  # a parameter request in the SDK's thread ends within SLICE
        if server is not None:
            server.stop()
            print(f'{PROG}: stopped; {bridge.forwarded} messages forwarded, '
                  f'{time.process_time() - cpu0:.2f} s CPU since listening', flush=True)
        gateway.close()
        executor.shutdown()
        bridge.destroy_node()
        helper.destroy_node()
        rclpy.try_shutdown()
    return 0

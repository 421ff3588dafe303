"""``composed --foxglove PORT``: the live view served from the composed process (:mod:`.tap`).

:func:`add_arguments` gives the composed process its two options, :func:`start` starts the
SDK's server on the recorder's stream (it prints the same "listening on ws://..." line as
``foxglove_live``, into ``logs/composed.log``) and :meth:`View.close` stops it after the
recorder finished the bag.  :func:`applies` is bringup's choice: in-process when the graph is
composed and its recorder records every topic it discovers, the bridge process otherwise.
"""
from __future__ import annotations

import argparse
import sys

DEFAULT_ADDRESS = '127.0.0.1'  # as foxglove_live's (cli.DEFAULT_ADDRESS)


def applies(args, ros_args) -> bool:
    """bringup: serve Foxglove from the composed process (``args`` its options; ``ros_args``
    the graph's remaps and namespace, with which the recorder records a topic list)."""
    return (args.foxglove is not None and args.composed is True and not args.no_record
            and not args.excite and not ros_args)


def composed_arguments(args) -> list[str]:
    """The composed process's options for bringup's ``--foxglove`` / ``--foxglove-address``."""
    return ['--foxglove', str(args.foxglove), '--foxglove-address', args.foxglove_address]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--foxglove', type=int, default=None, metavar='PORT',
                   help='serve the recorded topics to Foxglove on ws://ADDRESS:PORT (0: any '
                        'free port, printed); needs --record')
    p.add_argument('--foxglove-address', default=DEFAULT_ADDRESS, metavar='ADDRESS',
                   help=f'with --foxglove: the address to listen on (default {DEFAULT_ADDRESS})')


class View:
    """The server, the tap on the recorder and the parameter gateway of one composed run."""

    def __init__(self, recorder, executor, port: int, address: str, sim_time: bool):
        import foxglove  # the SDK, rclpy and the bridge's modules only when asked for
        from rclpy.node import Node

        from diffbot_interception.foxglove import cli
        from diffbot_interception.foxglove.bridge import Listener
        from diffbot_interception.foxglove.params import ParameterGateway
        from diffbot_interception.foxglove.tap import Tap
        context = recorder.context
        self.node = Node(cli.PROG, context=context)
        self.idle = Node(f'{cli.PROG}_readers', context=context, start_parameter_services=False,
                         enable_rosout=False)
        self.helper = Node(f'{cli.PROG}_parameters', context=context)
        self.gateway = ParameterGateway(self.helper, skip={
            n.get_fully_qualified_name() for n in (self.node, self.idle, self.helper)})
        self.tap = Tap(self.node, self.idle, foxglove.Context(), sim_time)
        self.listener = Listener(self.tap, self.gateway)
        self.executor, self.recording = executor, recorder.recording
        opts = argparse.Namespace(port=port, address=address, sim_time=sim_time)
        self.server = cli.start_server(opts, self.tap, self.listener, self.tap.fox_context)
        for name, (type_str, offers) in list(self.recording.added.items()):
            self.tap.add_topic(name, type_str, offers)
        self.recording.taps.append(self.tap)
        executor.add_node(self.node)
        print(cli.listening(opts, self.server), flush=True)

    def close(self) -> None:
        """Stop serving (after the recorder closed the bag)."""
        from diffbot_interception.foxglove.cli import PROG
        self.gateway.closing.set()
        if self.tap in self.recording.taps:
            self.recording.taps.remove(self.tap)
        self.server.stop()
        print(f'{PROG}: stopped; {self.tap.forwarded} messages forwarded (in the composed '
              'process, from the recorder)', flush=True)
        self.gateway.close()
        for node in (self.node, self.idle, self.helper):
            node.destroy_node()


def start(recorder, executor, args) -> View | None:
    """The view for composed's parsed ``args`` (None without ``--foxglove``).  Raises
    SystemExit(2) when there is no recorder or the port cannot be opened (one line on stderr)."""
    if args.foxglove is None:
        return None
    if recorder is None:
        print('composed: error: --foxglove serves the recorder\'s topics: it needs --record',
              file=sys.stderr, flush=True)
        raise SystemExit(2)
    return View(recorder, executor, args.foxglove, args.foxglove_address, args.sim_time)

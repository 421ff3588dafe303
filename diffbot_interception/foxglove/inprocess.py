"""``composed --foxglove PORT``: the live view of a composed run, fed by its recorder.

:func:`add_arguments` gives the composed process its two options; :func:`start` starts the
bridge process (:mod:`.feed`, which prints the same "listening on ws://..." line as
``foxglove_live``, into ``logs/composed.log``) and the tap on the recorder's stream
(:mod:`.tap`); :meth:`View.close` stops both after the recorder finished the bag.
:func:`applies` is bringup's choice: the fed bridge when the graph is composed and its
recorder records every topic it discovers, ``foxglove_live`` with its own readers otherwise.
"""
from __future__ import annotations

import argparse
import os
import select
import subprocess
import sys

DEFAULT_ADDRESS = '127.0.0.1'  # as foxglove_live's (cli.DEFAULT_ADDRESS)
SERVE_PERIOD = 0.05  # [s] the bridge's wanted topics are read this often
READY_TIMEOUT, STOP_TIMEOUT = 30.0, 3.0  # [s]
#: benchmark knob (A/B runs, not for use): ``dds`` gives a composed run foxglove_live's own readers
KNOB = 'DIFFBOT_FOXGLOVE'


def applies(args, ros_args) -> bool:
    """bringup: serve Foxglove from the composed process (``args`` its options; ``ros_args``
    the graph's remaps and namespace, with which the recorder records a topic list)."""
    return (args.foxglove is not None and args.composed is True and not args.no_record
            and not args.excite and not ros_args and os.environ.get(KNOB, '') != 'dds')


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
    """The bridge process of one composed run (:mod:`.feed`) and the tap on its recorder."""

    def __init__(self, recorder, executor, port: int, address: str, sim_time: bool):
        from rclpy.node import Node

        from diffbot_interception.foxglove.tap import SCAN_PERIOD, Tap
        back_r, back_w = os.pipe()
        cmd = [sys.executable, '-m', 'diffbot_interception.foxglove.feed', '--back-fd',
               str(back_w), '--port', str(port), '--address', address]
        self.proc = subprocess.Popen(cmd + (['--sim-time'] if sim_time else []),
                                     stdin=subprocess.PIPE, pass_fds=(back_w,))
        os.close(back_w)
        self.back = os.fdopen(back_r, 'rb', buffering=0)
        first = self._ready()
        context = recorder.context
        self.node = Node('foxglove_tap', context=context, start_parameter_services=False)
        self.idle = Node('foxglove_tap_readers', context=context,
                         start_parameter_services=False, enable_rosout=False)
        self.tap = Tap(self.proc.stdin.fileno(), self.node, self.idle)
        self.recording, self.lines = recorder.recording, first
        for name, (type_str, offers) in list(self.recording.added.items()):
            self.tap.add_topic(name, type_str, offers)
        self.recording.taps.append(self.tap)
        self.node.create_timer(SERVE_PERIOD, self.serve)
        self.node.create_timer(SCAN_PERIOD, self.tap.scan)
        executor.add_node(self.node)

    def _ready(self) -> bytes:
        """Wait for the bridge's first line; SystemExit(2) if it could not listen."""
        ready, _, _ = select.select([self.back], [], [], READY_TIMEOUT)
        line = os.read(self.back.fileno(), 4096) if ready else b''
        if not line.startswith(b'ready '):
            self.proc.kill()
            self.proc.wait()
            print('composed: error: the Foxglove bridge did not start: '
                  f'{line.decode(errors="replace").strip() or "no answer"}', file=sys.stderr,
                  flush=True)
            raise SystemExit(2)
        os.set_blocking(self.back.fileno(), False)
        return line.split(b'\n', 1)[1]

    def serve(self) -> None:
        """The bridge's ``want`` lines (the latest counts); the queue is due for writing."""
        try:
            self.lines += os.read(self.back.fileno(), 65536)
        except BlockingIOError:
            pass
        if b'\n' in self.lines:
            done, self.lines = self.lines.rsplit(b'\n', 1)
            wants = [ln for ln in done.split(b'\n') if ln.startswith(b'want ')]
            if wants:
                ids = wants[-1][5:].decode().strip()
                self.tap.want({int(i) for i in ids.split(',') if i})
        self.tap.retire_readers()
        if self.tap.flush_due:  # no message since the last tick to write the queue: here
            self.tap.flush()
        self.tap.flush_due = True  # the recorder's thread writes the queue with its next message

    def close(self) -> None:
        """Stop the bridge (after the recorder closed the bag): its stdin ends."""
        if self.tap in self.recording.taps:
            self.recording.taps.remove(self.tap)
        self.tap.flush()
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        print(f'composed: the Foxglove tap sent {self.tap.sent} messages, dropped '
              f'{self.tap.dropped}', flush=True)
        self.back.close()
        for node in (self.node, self.idle):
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

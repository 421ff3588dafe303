"""Process supervision for bringup: start node processes, watch them, stop them cleanly.

Stop order: every node but the recorder gets SIGINT (the controller publishes its
final zero command), then the recorder (so it records that zero and finalises the
bag); whatever is still alive after the grace period is killed.  No process is left
behind, whatever ended the run.
"""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

POLL = 0.05  # [s]
GRACE = 1.2  # [s] per stop phase; a crash ends bringup within 3 s


@dataclass
class NodeProcess:
    """One node: its module, extra ROS arguments and where its log goes."""

    name: str
    module: str
    extra: list
    params: Path
    run_dir: Path
    use_sim_time: bool
    proc: subprocess.Popen | None = None
    args: list = field(default_factory=list)  # the module's own arguments, before --ros-args

    @property
    def log_path(self) -> Path:
        return self.run_dir / 'logs' / f'{self.name}.log'

    def start(self, env) -> None:
        cmd = [sys.executable, '-m', self.module, *self.args, '--ros-args', '--params-file', str(self.params),
               '-p', f'use_sim_time:={"true" if self.use_sim_time else "false"}', *self.extra]
        with open(self.log_path, 'wb') as log:
            self.proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                                         stdin=subprocess.DEVNULL)

    @property
    def records(self) -> bool:
        """True for the recorder (stopped last, once the others sent their last messages)."""
        return self.name == 'recorder'

    def exit_message(self, code: int) -> str:
        return (f'node {self.name!r} exited with code {code}; its last log lines '
                f'({self.log_path}):\n{self.tail()}')

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def tail(self, n: int = 12) -> str:
        try:
            lines = self.log_path.read_text(errors='replace').splitlines()
        except OSError:
            return '(no log)'
        return '\n'.join('    ' + line for line in lines[-n:]) or '    (empty log)'


@dataclass
class Status:
    finished: bool = False
    failed: bool = False
    interrupted: bool = False
    message: str = ''


class Supervisor:
    """Run ``procs`` until ``end_node`` exits 0, ``wall_limit`` [s] passes, or a signal."""

    def __init__(self, procs, env, end_node=None, wall_limit=None, startup_gap=0.4):
        self.procs, self.env = procs, env
        self.end_node, self.wall_limit, self.startup_gap = end_node, wall_limit, startup_gap
        self.signal = None
        self._last_progress = 0.0

    def _on_signal(self, signum, _frame):
        self.signal = signum

    def run(self) -> Status:
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            status = self._run()
        finally:
            self.stop_all()
            for s, h in old.items():
                signal.signal(s, h)
        return status

    def _run(self) -> Status:
        t0 = time.monotonic()
        for p in self.procs:  # recorder first, plant last: listeners exist before data flows
            p.start(self.env)
            deadline = time.monotonic() + self.startup_gap
            while time.monotonic() < deadline:
                if self.signal is not None:
                    return Status(interrupted=True, message='interrupted during start-up')
                time.sleep(POLL)
        while True:
            if self.signal is not None:
                return Status(interrupted=True, message=f'stopped by signal {self.signal}')
            for p in self.procs:
                code = p.proc.poll()
                if code is None:
                    continue
                if p.name == self.end_node and code == 0:
                    if not p.records:  # a process with the recorder in it has drained
                        time.sleep(0.3)  # let the last messages reach the recorder
                    return Status(finished=True, message=f'{p.name} finished the scenario')
                return Status(failed=True, message=p.exit_message(code))
            self._progress()
            if self.wall_limit is not None and time.monotonic() - t0 > self.wall_limit:
                return Status(finished=True, message='scenario time elapsed')
            time.sleep(POLL)

    def _progress(self, period: float = 3.0) -> None:
        """Every few seconds, the end node's latest 'progress:' log line."""
        now = time.monotonic()
        if self.end_node is None or now - self._last_progress < period:
            return
        self._last_progress = now
        node = next(p for p in self.procs if p.name == self.end_node)
        lines = [ln for ln in node.tail(3).splitlines() if 'progress:' in ln]
        if lines:
            print(f'bringup: {lines[-1].split("progress:", 1)[1].strip()}', flush=True)

    def stop_all(self) -> None:
        """SIGINT the nodes, then the recorder; kill what outlives the grace period."""
        first = [p for p in self.procs if not p.records]
        last = [p for p in self.procs if p.records]
        for group in (first, last):
            for p in group:
                if p.alive():
                    p.proc.send_signal(signal.SIGINT)
            deadline = time.monotonic() + GRACE
            while any(p.alive() for p in group) and time.monotonic() < deadline:
                time.sleep(POLL)
        for p in self.procs:
            if p.alive():
                p.proc.kill()
            if p.proc is not None:
                p.proc.wait()

"""Process supervision for bringup: start node processes, watch them, stop them cleanly.

Each node runs in a session of its own, so a terminal's Ctrl-C or hang-up reaches
bringup alone, which stops the graph in order: every node but the recorder gets
SIGINT (the controller publishes its final zero command), then the recorder (so it
records that zero and finalises the bag, with up to RECORDER_GRACE for it); whatever
is still alive after its phase is killed.  No process is left behind, whatever ended
the run: should bringup itself die, every node gets SIGTERM from the kernel
(:mod:`diffbot_interception.nodes.lifeline`).  In lockstep a :class:`.stall_watch.StallWatch` ends a run whose
steps stopped, naming the node.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from diffbot_interception.contract import END_MARK, PARENT_ENV
from diffbot_interception.launch.status_log import StatusLog
from diffbot_interception.nodes.rt_sched import RT_VAR

POLL = 0.05  # [s]
GRACE = 1.2  # [s] for the nodes to stop; a crash ends bringup within 3 s
#: [s] for the recorder to drain its queue (at most 2 s) and finalise the bag, bounded
RECORDER_GRACE = 10.0
STALL_CHECK = 0.5  # [s] between reads of the nodes' progress
#: [s] between starting two processes: only their order matters (the recorder and the
#: listeners first); lockstep waits for subscribers, realtime starts at ros.start_time
STARTUP_GAP = 0.1
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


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
    rt_priority: int = 0  # SCHED_FIFO priority of the process (nodes/rt_sched.py; 0: normal)

    @property
    def log_path(self) -> Path:
        return self.run_dir / 'logs' / f'{self.name}.log'

    def start(self, env) -> None:
        cmd = [sys.executable, '-m', self.module, *self.args, '--ros-args', '--params-file',
               str(self.params), '-p', f'use_sim_time:={"true" if self.use_sim_time else "false"}',
               *self.extra]
        env = dict(env, **{PARENT_ENV: str(os.getpid())})
        if self.rt_priority:
            env[RT_VAR] = str(self.rt_priority)
        with open(self.log_path, 'wb') as log:
            self.proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                                         stdin=subprocess.DEVNULL, start_new_session=True)

    def state(self) -> str:
        """The kernel's process state ('stopped', 'running'...), '' if unknown."""
        try:
            with open(f'/proc/{self.proc.pid}/stat') as fh:
                code = fh.read().rsplit(')', 1)[1].split()[0]
        except (OSError, IndexError, AttributeError):
            return ''
        return {'T': 'stopped', 't': 'stopped (traced)', 'R': 'running', 'S': 'sleeping',
                'D': 'in uninterruptible wait', 'Z': 'exited'}.get(code, code)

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
    #: seconds [s] each stop phase took: {'nodes': ..., 'recorder': ...}
    stop_times: dict = field(default_factory=dict)


class Supervisor:
    """Run ``procs`` until ``end_node`` (or one of ``also_end``) exits 0, ``wall_limit`` [s]
    passes, a signal, or (with a ``stall`` watch) a lockstep stall."""

    def __init__(self, procs, env, end_node=None, wall_limit=None, startup_gap=STARTUP_GAP,
                 stall=None, also_end=(), watch=None):
        self.procs, self.env = procs, env
        self.end_node, self.wall_limit, self.startup_gap = end_node, wall_limit, startup_gap
        self.stall, self._stall_at = stall, 0.0
        self.also_end = tuple(also_end)
        self.watch = watch   # called at each poll (bringup --standing: the navigation lines)
        self.signal = None
        self._last_progress = 0.0
        self.status_log = StatusLog({p.name: p.log_path for p in procs})

    def _on_signal(self, signum, _frame):
        self.signal = signum

    def run(self) -> Status:
        old = {s: signal.signal(s, self._on_signal) for s in SIGNALS}
        try:
            status = self._run()
        finally:
            times = self.stop_all()
            for s, h in old.items():
                signal.signal(s, h)
        status.stop_times = times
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
                if (p.name == self.end_node or p.name in self.also_end) and code == 0:
                    if not p.records:  # a process with the recorder in it has drained
                        time.sleep(0.3)  # let the last messages reach the recorder
                    return Status(finished=True, message=f'{p.name} finished the scenario')
                return Status(failed=True, message=p.exit_message(code))
            self._progress()
            if self.watch is not None:
                self.watch()
            stalled = self._stalled()
            if stalled is not None:
                return stalled
            if self.wall_limit is not None and time.monotonic() - t0 > self.wall_limit:
                return Status(finished=True, message='scenario time elapsed')
            time.sleep(POLL)

    def _progress(self, period: float = 3.0) -> None:
        """Every few seconds, the end node's latest 'progress:' log line and the worst
        diagnostics status of the nodes since the previous line (:mod:`.status_log`)."""
        now = time.monotonic()
        if now - self._last_progress < period:
            return
        self._last_progress = now
        parts = []
        if self.end_node is not None:
            node = next(p for p in self.procs if p.name == self.end_node)
            lines = [ln for ln in node.tail(3).splitlines() if 'progress:' in ln]
            parts += [lines[-1].split('progress:', 1)[1].strip()] if lines else []
        status = self.status_log.summary()
        if status:
            parts.append(status)
        if parts:
            print(f'bringup: {"; ".join(parts)}', flush=True)

    def _stalled(self) -> Status | None:
        """A failed Status naming the node whose output stopped, once the watch says so."""
        now = time.monotonic()
        if self.stall is None or now - self._stall_at < STALL_CHECK:
            return None
        self._stall_at = now
        found = self.stall.check(now)
        if found is None:
            return None
        name, reason = found
        node = next((p for p in self.procs if p.name == name), None)
        state = node.state() if node is not None else ''
        where = f' (process {state})' if state else ''
        tail = f'; its last log lines ({node.log_path}):\n{node.tail()}' if node else ''
        return Status(failed=True, message=(
            f'no lockstep progress for {self.stall.timeout:g} s (ros.lockstep_stall_timeout): '
            f'node {name!r}{where}: {reason}{tail}'))

    def stop_all(self) -> dict:
        """SIGINT the nodes, then the recorder; kill what outlives its phase.

        Returns the seconds each phase took, ``{'nodes': s, 'recorder': s}``, and the
        names of the processes that had to be killed, ``{'killed': [...]}``.
        """
        first = [p for p in self.procs if not p.records]
        last = [p for p in self.procs if p.records]
        times = {}
        for label, group, grace in (('nodes', first, GRACE), ('recorder', last, RECORDER_GRACE)):
            start = time.monotonic()
            for p in group:
                if p.alive():
                    p.proc.send_signal(signal.SIGINT)
            deadline = start + grace
            while any(p.alive() for p in group) and time.monotonic() < deadline:
                time.sleep(POLL)
            if any(p.proc is not None for p in group):
                times[label] = time.monotonic() - start
        times['killed'] = [p.name for p in self.procs if p.alive()]
        for p in self.procs:
            if p.alive():
                p.proc.kill()
            if p.proc is not None:
                p.proc.wait()
        return times


#: bringup's composed mode: the whole graph (and the recorder) as one supervised process,
#: ``python -m diffbot_interception.nodes.composed``: the same params file and ROS
#: arguments as each process of ``--processes`` gets, one log (``logs/composed.log``)
COMPOSED_MODULE = 'diffbot_interception.nodes.composed'
COMPOSED_NAME = 'composed'


@dataclass
class ComposedProcess(NodeProcess):
    """The composed graph process; ``members`` are the node names it runs."""

    members: list = field(default_factory=list)

    @property
    def records(self) -> bool:
        return '--record' in self.args

    def exit_message(self, code: int) -> str:
        """Name the failed node (from the runner's last line), not just the process."""
        why = ''
        try:
            lines = self.log_path.read_text(errors='replace').splitlines()
            why = next((ln[len(END_MARK):] for ln in reversed(lines)
                        if ln.startswith(END_MARK)), '')
        except OSError:
            pass
        head = why or (f'the composed process ({", ".join(self.members)}) exited with code '
                       f'{code}')
        return f'{head} (exit {code}); its last log lines ({self.log_path}):\n{self.tail()}'


def composed_process(names, record: Path | None, sim_time: bool, params: Path, run_dir: Path,
                     extra=(), topics=None) -> ComposedProcess:
    """The process that runs ``names`` (and the recorder into ``record``) on one executor.

    ``extra``: further ROS arguments (remaps, namespace), as every process gets them;
    ``topics``: the topics the recorder records (a namespaced or remapped graph's own), all
    it discovers when None.
    """
    args = ['--nodes', ','.join(names)]
    args += ['--record', str(record)] if record is not None else []
    args += ['--topics', ','.join(topics)] if record is not None and topics else []
    args += ['--sim-time'] if sim_time else []
    members = (['recorder'] if record is not None else []) + list(names)
    return ComposedProcess(COMPOSED_NAME, COMPOSED_MODULE, list(extra), params, run_dir, False, args=args,
                           members=members)

"""Start, track and stop the processes of a ROS graph, leaving none behind.

Every graph lives in a ROS_DOMAIN_ID of its own with localhost-only discovery
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), so graphs never cross-talk with each other or
with anything else on the network.  Domains come from
:mod:`.domains`: each process claims its own ids with a lock file, so test processes
running side by side (pytest-xdist workers, two checkouts) never share one.

A `GraphProcess` (bringup, or one node) is started in a session of its own, so its
process group holds every process it starts, and with a tag of its own in its
environment (``DIFFBOT_GRAPH_TAG``), which its descendants inherit even if they leave the
group.  `GraphProcess.stop` sends SIGINT (as Ctrl-C would), waits, kills it if it does
not exit, and then stops every process still in its group or carrying its tag (SIGINT,
then SIGKILL): a node whose bringup was killed does not outlive it.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import psutil

from diffbot_interception.testing.domains import claim, next_domain  # noqa: F401  (the harness's domains)

TAG_VAR = 'DIFFBOT_GRAPH_TAG'
NODE_PREFIX = 'diffbot_interception.nodes.'


def graph_env(domain: int, base: dict | None = None) -> dict:
    """Environment of a graph process: ``base`` (default os.environ) in domain ``domain``,
    localhost-only discovery, unbuffered Python output."""
    env = dict(os.environ if base is None else base, ROS_DOMAIN_ID=str(domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    env.pop('ROS_LOCALHOST_ONLY', None)  # deprecated; it would override the range
    return env


def bringup_cmd(out: Path, domain: int, *args) -> list[str]:
    """Command line of ``bringup --out OUT --domain-id DOMAIN ARGS...`` in this Python."""
    return [sys.executable, '-m', 'diffbot_interception.launch.bringup', '--out', str(out),
            '--domain-id', str(domain), *map(str, args)]


def diffbot_cmd(*args) -> list[str]:
    """Command line of ``diffbot ARGS...`` (the offline tools) in this Python."""
    return [sys.executable, '-m', 'diffbot_interception.tools.cli', *map(str, args)]


def run_diffbot(*args, timeout: float = 120.0, **kwargs) -> subprocess.CompletedProcess:
    """``diffbot ARGS...`` to its end, its output as text (``kwargs``: cwd, env of subprocess.run)."""
    return subprocess.run(diffbot_cmd(*args), capture_output=True, text=True, timeout=timeout,
                          **kwargs)


def node_cmd(module: str, params: Path | None = None, *ros_args) -> list[str]:
    """Command line of one node (``controller_node``, ...) with its params file."""
    cmd = [sys.executable, '-m', NODE_PREFIX + module, '--ros-args']
    if params is not None:
        cmd += ['--params-file', str(params)]
    return cmd + [str(a) for a in ros_args]


def running(proc: psutil.Process) -> bool:
    """``proc`` still exists and is not a zombie."""
    try:
        return proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False


def tagged(value: str, var: str = TAG_VAR, pgid: int | None = None) -> list[psutil.Process]:
    """Live processes (not this one) whose environment has ``var=value``, or in group ``pgid``."""
    found = []
    for proc in psutil.process_iter():
        if proc.pid == os.getpid():
            continue
        try:
            if pgid is not None and os.getpgid(proc.pid) == pgid or \
                    proc.environ().get(var) == value:
                if proc.status() != psutil.STATUS_ZOMBIE:
                    found.append(proc)
        except (psutil.Error, OSError):  # gone, or not ours to read
            continue
    return found


def end_processes(procs, grace: float = 2.0) -> list[psutil.Process]:
    """SIGINT ``procs``, SIGKILL those alive after ``grace`` [s]; returns the ones killed."""
    procs = [p for p in procs if running(p)]
    for p in procs:
        try:
            p.send_signal(signal.SIGINT)
        except psutil.Error:
            pass
    _, alive = psutil.wait_procs(procs, timeout=grace)
    for p in alive:
        try:
            p.kill()
        except psutil.Error:
            pass
    psutil.wait_procs(alive, timeout=5.0)
    return alive


def gone(procs, timeout: float = 5.0) -> bool:
    """True once every process of ``procs`` has exited (waits up to ``timeout`` [s])."""
    _, alive = psutil.wait_procs(list(procs), timeout=timeout)
    return not [p for p in alive if running(p)]


class GraphProcess(subprocess.Popen):
    """A graph process (bringup or a node) in a session of its own; `stop` leaves nothing.

    Parameters
    ----------
    args : list of str
        Command line.
    domain : int
        ROS_DOMAIN_ID of the graph (see `graph_env`).
    log : path, optional
        Send stdout and stderr there (``log_path``); otherwise as ``kwargs`` say.
    env : dict, optional
        Base environment (default os.environ); domain, discovery and tag are set on it.
    **kwargs
        Further `subprocess.Popen` arguments (``stdout``, ``text``, ``cwd``, ...).
    """

    def __init__(self, args, domain: int, *, log=None, env=None, **kwargs):
        self.tag, self.domain = uuid.uuid4().hex, domain
        self.log_path = None if log is None else Path(log)
        self.tracked: dict[int, psutil.Process] = {}
        self.outlived: list[psutil.Process] = []  # what `stop` had to end after the main one
        self.drained = ('', '')  # output read by `stop` from pipes nobody had read
        env = dict(graph_env(domain, env), **{TAG_VAR: self.tag})
        kwargs.setdefault('stdin', subprocess.DEVNULL)
        if self.log_path is None:
            super().__init__(args, env=env, start_new_session=True, **kwargs)
            return
        with open(self.log_path, 'wb') as fh:
            super().__init__(args, env=env, start_new_session=True, stdout=fh,
                             stderr=subprocess.STDOUT, **kwargs)

    def members(self) -> list[psutil.Process]:
        """Live processes of this graph but the main one: its group, its tag, the tracked."""
        found = {p.pid: p for p in tagged(self.tag, pgid=self.pid)}
        found.update((pid, p) for pid, p in self.tracked.items() if running(p))
        found.pop(self.pid, None)
        return list(found.values())

    def track(self) -> dict[int, psutil.Process]:
        """Remember every current descendant (by PID); returns all tracked so far."""
        try:
            for child in psutil.Process(self.pid).children(recursive=True):
                self.tracked.setdefault(child.pid, child)
        except psutil.Error:
            pass
        return self.tracked

    def nodes(self) -> dict[str, psutil.Process]:
        """``{node short name ('plant', ...): process}`` of the descendants running a node."""
        out = {}
        for _pid, proc in self.track().items():
            try:
                cmd = proc.cmdline()
            except psutil.Error:
                continue
            for part in cmd:
                if part.startswith(NODE_PREFIX):
                    out[part[len(NODE_PREFIX):].removesuffix('_node')] = proc
        return out

    def _wait_draining(self, timeout: float) -> None:
        """Wait for the exit, reading the pipes (if any) so the process cannot block on them."""
        pipes = [s for s in (self.stdout, self.stderr) if s is not None and not s.closed]
        if pipes:
            out, err = self.communicate(timeout=timeout)
            self.drained = (out or '', err or '')
        else:
            self.wait(timeout=timeout)

    def stop(self, timeout: float = 15.0, grace: float = 2.0) -> list[psutil.Process]:
        """SIGINT, ``timeout`` [s] to exit, SIGKILL; then end what is left of the graph.

        Returns the processes that outlived the main one (also kept in ``outlived``).
        """
        if self.poll() is None:
            self.track()
            self.send_signal(signal.SIGINT)
            try:
                self._wait_draining(timeout)
            except subprocess.TimeoutExpired:
                self.kill()
                self._wait_draining(5.0)
        left = self.members()
        end_processes(left, grace)
        self.outlived += left
        return left

    def __exit__(self, exc_type, value, traceback):
        try:
            self.stop()
        finally:
            super().__exit__(exc_type, value, traceback)


def start_bringup(out: Path, *args, domain: int | None = None, log=None,
                  **kwargs) -> GraphProcess:
    """bringup as a `GraphProcess`; stdout/stderr to ``log`` or to text pipes."""
    domain = next_domain() if domain is None else domain
    if log is None:
        kwargs.update(stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return GraphProcess(bringup_cmd(out, domain, *args), domain, log=log, **kwargs)


def run_bringup(out: Path, *args, timeout: float = 180.0, domain: int | None = None,
                **kwargs) -> subprocess.CompletedProcess:
    """bringup to its end (``timeout`` [s], then stopped and TimeoutExpired raised)."""
    with start_bringup(out, *args, domain=domain, **kwargs) as proc:
        try:
            stdout, stderr = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.stop()
            raise subprocess.TimeoutExpired(proc.args, timeout, *proc.drained) from None
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


def start_node(module: str, domain: int, params: Path | None = None, *ros_args,
               log=None, **kwargs) -> GraphProcess:
    """One node (``plant_node``, ...) as a `GraphProcess` in ``domain``."""
    return GraphProcess(node_cmd(module, params, *ros_args), domain, log=log, **kwargs)


def node_log(run_dir: Path, name: str) -> Path:
    """The log holding node ``name``'s lines: its own process's, or the composed process's
    (bringup's default for a simulation runs every node in one process)."""
    own = Path(run_dir) / 'logs' / f'{name}.log'
    return own if own.exists() else Path(run_dir) / 'logs' / 'composed.log'


def wait_until(cond, timeout: float, what: str, period: float = 0.05) -> None:
    """Poll ``cond()`` until true; TimeoutError naming ``what`` after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise TimeoutError(f'{what} not within {timeout:g} s')
        time.sleep(period)


def wait_for_logs(run_dir: Path, names, timeout: float = 30.0) -> None:
    """Wait until every named node of a bringup run has a log file (was started)."""
    wait_until(lambda: all((run_dir / 'logs' / f'{n}.log').exists() for n in names), timeout,
               f'log files of the nodes {list(names)}')


def wait_for_text(path: Path, text: str, timeout: float = 15.0) -> str:
    """Wait until ``text`` appears in the file ``path``; returns the file's text."""
    found = []

    def seen() -> bool:
        body = path.read_text(errors='replace') if path.exists() else ''
        found[:] = [body]
        return text in body
    try:
        wait_until(seen, timeout, f'{text!r} in {path}')
    except TimeoutError as exc:
        raise TimeoutError(f'{exc}; it holds:\n{found[0] if found else ""}') from None
    return found[0]


def watch(proc: GraphProcess, timeout: float, tick=None, period: float = 0.25,
          stop=None) -> str:
    """Let ``proc`` run, tracking its processes; ``tick(period)`` (default sleep) each turn.

    Returns ``'exited'``, ``'timeout'`` (after ``timeout`` [s]) or ``'stopped'`` (once
    ``stop()`` is true); the caller decides what to do with a process still running.
    """
    t0 = time.monotonic()
    while proc.poll() is None:
        proc.track()
        if stop is not None and stop():
            return 'stopped'
        if time.monotonic() - t0 > timeout:
            return 'timeout'
        (tick or time.sleep)(period)
    return 'exited'

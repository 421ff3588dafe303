"""Helpers for tests that run real ROS graphs: domains, bringup subprocesses, listeners.

Every graph gets a ROS_DOMAIN_ID of its own (graph tests use 80-99 and 100-101;
the recorder tests 60-79) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, so tests never
cross-talk with each other or with anything else on the network.
"""
from __future__ import annotations

import itertools
import os
import subprocess
import sys
import time
from pathlib import Path

import psutil

_DOMAINS = itertools.cycle(range(80, 100))
#: recorder parameter for tests that count a publisher's data: the graph's own bookkeeping
#: (each process's /parameter_events, the recorder's own /diagnostics) is recorded by default
DATA_ONLY = "exclude_topics:=['/rosout', '/parameter_events', '/diagnostics']"


def next_domain() -> int:
    return next(_DOMAINS)


def graph_env(domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env.pop('ROS_LOCALHOST_ONLY', None)  # deprecated; it would override the range
    return env


def bringup_cmd(out: Path, domain: int, *args) -> list:
    return [sys.executable, '-m', 'diffbot_interception.bringup', '--out', str(out),
            '--domain-id', str(domain), *args]


def run_bringup(out: Path, *args, timeout=180, domain=None) -> subprocess.CompletedProcess:
    domain = next_domain() if domain is None else domain
    return subprocess.run(bringup_cmd(out, domain, *args), capture_output=True, text=True,
                          timeout=timeout, env=graph_env(domain), stdin=subprocess.DEVNULL)


def start_bringup(out: Path, *args, domain=None) -> subprocess.Popen:
    domain = next_domain() if domain is None else domain
    return subprocess.Popen(bringup_cmd(out, domain, *args), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=graph_env(domain),
                            stdin=subprocess.DEVNULL)


def wait_for_logs(run_dir: Path, names, timeout=30.0) -> None:
    """Wait until every named node has written a log file (i.e. was started)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if all((run_dir / 'logs' / f'{n}.log').exists() for n in names):
            return
        time.sleep(0.1)
    raise TimeoutError(f'nodes {names} did not start within {timeout} s')


def node_pids(parent: subprocess.Popen) -> dict:
    """``{node module short name: psutil.Process}`` of bringup's children."""
    out = {}
    for child in psutil.Process(parent.pid).children(recursive=True):
        try:
            cmd = child.cmdline()
        except psutil.Error:
            continue
        for part in cmd:
            if part.startswith('diffbot_interception.nodes.'):
                out[part.rsplit('.', 1)[1].replace('_node', '')] = child
    return out


def gone(procs, timeout=5.0) -> bool:
    _, alive = psutil.wait_procs(list(procs), timeout=timeout)
    return not alive


class Listener:
    """An rclpy context of the test process on a given domain, spun in a thread."""

    def __init__(self, domain: int):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node('test_listener', context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float, until=None) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)
            if until is not None and until():
                return

    def close(self) -> None:
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)

"""The graph harness as the tests import it (``from rosgraph import ...``).

Everything lives in ``diffbot_interception.testing`` (shared with the benchmarks); see
its ``graph`` module for the domains each test file uses and how processes are stopped.
"""
from diffbot_interception.testing.graph import (  # noqa: F401
    GraphProcess,
    bringup_cmd,
    claim,
    gone,
    graph_env,
    next_domain,
    node_cmd,
    node_log,
    run_bringup,
    start_bringup,
    start_node,
    wait_for_logs,
    wait_for_text,
    wait_until,
)
from diffbot_interception.testing.listener import Listener  # noqa: F401

#: recorder parameter for tests that count a publisher's data: the graph's own bookkeeping
#: (each process's /parameter_events, the recorder's own /diagnostics) is recorded by default
DATA_ONLY = "exclude_topics:=['/rosout', '/parameter_events', '/diagnostics']"


def node_pids(proc) -> dict:
    """``{node short name: psutil.Process}`` of a bringup's nodes: ``proc.nodes()`` of a
    GraphProcess, or its children found with psutil for a plain Popen (tests written before
    the harness)."""
    if hasattr(proc, 'nodes'):
        return proc.nodes()
    import psutil
    out = {}
    for child in psutil.Process(proc.pid).children(recursive=True):
        try:
            cmd = child.cmdline()
        except psutil.Error:
            continue
        for part in cmd:
            if part.startswith('diffbot_interception.nodes.'):
                out[part.rsplit('.', 1)[1].replace('_node', '')] = child
    return out

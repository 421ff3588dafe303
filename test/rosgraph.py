"""The graph harness as the tests import it (``from rosgraph import ...``).

Everything lives in ``diffbot_interception.testing`` (shared with the benchmarks); see
its ``graph`` module for the domains each test file uses and how processes are stopped.
"""
from diffbot_interception.testing.graph import (GraphProcess, bringup_cmd, gone, graph_env,  # noqa: F401
                                                next_domain, node_cmd, run_bringup, start_bringup,
                                                start_node, wait_for_logs, wait_for_text,
                                                wait_until)
from diffbot_interception.testing.listener import Listener  # noqa: F401

#: recorder parameter for tests that count a publisher's data: the graph's own bookkeeping
#: (each process's /parameter_events, the recorder's own /diagnostics) is recorded by default
DATA_ONLY = "exclude_topics:=['/rosout', '/parameter_events', '/diagnostics']"


def node_pids(proc: GraphProcess) -> dict:
    """``{node short name: psutil.Process}`` of a bringup's nodes: ``proc.nodes()``, kept under
    its old name for tests written before the harness."""
    return proc.nodes()

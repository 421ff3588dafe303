"""An rclpy context of the calling process on a graph's domain, spun on demand.

Tests use it to play the other side of a graph (publish inputs, collect outputs); the
benchmarks to receive /clock.  Discovery is localhost-only, as for the graph processes.
"""
from __future__ import annotations

import os
import time


class Listener:
    """An rclpy context and node (``node``) in ROS domain ``domain``, spun by `spin_for`.

    Parameters
    ----------
    domain : int
        ROS_DOMAIN_ID.
    name : str
        Node name.
    """

    def __init__(self, domain: int, name: str = 'test_listener'):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'  # read by rclpy.init
        os.environ.pop('ROS_LOCALHOST_ONLY', None)
        self.domain = domain
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float, until=None) -> bool:
        """Spin for up to ``seconds`` [s], or until ``until()`` is true; returns whether it was."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)
            if until is not None and until():
                return True
        return until is not None and bool(until())

    def close(self) -> None:
        """Shut the executor, the node and the context down."""
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)

    def __enter__(self) -> Listener:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

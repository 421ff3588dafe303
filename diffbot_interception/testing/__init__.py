"""Helpers for the test suite and the benchmarks: real ROS graphs as processes.

Nothing in the nodes or the tools imports this package.  ``graph`` starts, tracks and
stops the processes of a graph (bringup or single nodes); ``listener`` is an rclpy
context of the calling process on a graph's domain; ``leaks`` is the pytest plugin that
fails a test which leaves a process behind.
"""

"""The ROS 2 nodes of the graph.

A node process that bringup starts with ``ros.rt_priority`` takes SCHED_FIFO here, at the
first import of this package (``python -m diffbot_interception.nodes.X``), before numpy's
and rclpy's imports start threads, so that every thread of the process inherits it
(:mod:`.rt_sched`; nothing happens without bringup's variable).
"""
from diffbot_interception.nodes import rt_sched as _rt_sched

_rt_sched.apply_from_env()

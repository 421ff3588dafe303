"""The path followers in the controller node's /odom callback (issue 24 item 3): RPP and
Graceful at 1 kHz, MPPI (batch 1000, 56 x 0.05 s = 2.8 s, Nav2's defaults) at 50 Hz.

A real ControllerNode (realtime, active, ``controller.name`` rpp | graceful | mppi) in this
process, its path from a /reference_plan (a 1 m circle at 0.4 m/s over 120 s) handed to its
plan callback.  Each period the benchmark serializes a nav_msgs/Odometry stamped now and
calls the node's /odom subscription callback with the raw CDR bytes, exactly what the
executor calls: decoding, the input gate, the follower kernel, the limits, the diagnostics
counts and the publication of /cmd_vel (to DDS; nobody listens).  Only that call is timed
(``time.perf_counter_ns``, and the thread's CPU time); the calls are paced at the period
(sleeping to the next), and the pose comes from a plain unicycle driven by the commands, so
every call sees a new pose.  The process is pinned to one CPU and numba to one thread.
The 1-minute load average is printed before and after: other sessions share the cores, and
on a loaded machine the wall-clock figures include waiting for a core.

``python benchmarks/bench_follower_node.py [--seconds S] [--only rpp graceful mppi]``
prints, per follower: period, calls, p50 / p99 / max of the callback's wall time and its
p50 / p99 CPU time [us], the share of calls that overran the period, and whether p99 fits.
"""
from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault('NUMBA_NUM_THREADS', '1')

import numpy as np  # noqa: E402

PERIODS = {'rpp': 0.001, 'graceful': 0.001, 'mppi': 0.02}  # [s] 1 kHz, 1 kHz, 50 Hz
CIRCLE = {'scenario.v_d': 0.4, 'scenario.w_d': 0.4, 'scenario.ref_x0': 1.0, 'scenario.ref_y0': 0.0,
          'scenario.ref_theta0': math.pi / 2, 'scenario.x0': 1.0, 'scenario.y0': 0.0,
          'scenario.theta0': math.pi / 2, 'scenario.duration': 120.0}


def _node(name: str, period: float):
    """A realtime ControllerNode running follower ``name``, active, with the circle's plan."""
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64MultiArray

    from diffbot_interception.core.params import load_config
    from diffbot_interception.core.reference import build_reference
    from diffbot_interception.nodes.controller_node import ControllerNode
    from diffbot_interception.wire.messages import fill_plan
    overrides = {**CIRCLE, 'ros.mode': 'realtime', 'controller.name': name,
                 'scenario.dt_control': period, 'ros.input_timeout': 1.0}
    node = ControllerNode(f'controller_{name}',
                          parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
    plan = Float64MultiArray()
    fill_plan(plan, build_reference(load_config(None, overrides)).tp, node.get_clock().now().nanoseconds)
    node._on_plan(plan)
    return node


def _odom_callback(node):
    """The /odom subscription's callback as the executor calls it (raw CDR in)."""
    for sub in node.subscriptions:
        if sub.topic_name.endswith('/odom'):
            return sub.callback
    raise RuntimeError('the controller has no /odom subscription')


def measure(name: str, seconds: float) -> dict:
    """Time the /odom callback of follower ``name`` at its period for ``seconds`` [s]."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    from diffbot_interception.wire.messages import fill_pose_twist, set_stamp
    period = PERIODS[name]
    node = _node(name, period)
    callback, sent = _odom_callback(node), []
    node.publish = (lambda publish: lambda t, v, w: (sent.append((v, w)), publish(t, v, w)))(node.publish)
    x, y, th, v, w = 1.0, 0.0, math.pi / 2, 0.0, 0.0
    msg, wall, cpu = Odometry(), [], []
    n = int(seconds / period)
    next_at = time.perf_counter()
    for _ in range(n):
        set_stamp(msg.header, node.get_clock().now().nanoseconds, 'odom')
        fill_pose_twist(msg, x, y, th, v, w)
        data = serialize_message(msg)
        c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
        callback(data)
        wall.append(time.perf_counter_ns() - t0)
        cpu.append(time.thread_time_ns() - c0)
        if sent:  # our own unicycle, the command applied at once
            v, w = sent[-1]
        x, y, th = x + v * math.cos(th) * period, y + v * math.sin(th) * period, th + w * period
        next_at += period
        time.sleep(max(0.0, next_at - time.perf_counter()))
    off = math.hypot(x, y) - 1.0
    node.destroy_node()
    wall_us, cpu_us = np.array(wall) / 1e3, np.array(cpu) / 1e3
    return dict(name=name, period_us=period * 1e6, calls=n, commands=len(sent),
                p50=np.percentile(wall_us, 50), p99=np.percentile(wall_us, 99), max=wall_us.max(),
                cpu_p50=np.percentile(cpu_us, 50), cpu_p99=np.percentile(cpu_us, 99),
                overran=float(np.mean(wall_us > period * 1e6)), off_path=off,
                fits=bool(np.percentile(wall_us, 99) < period * 1e6))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--seconds', type=float, default=10.0, help='per follower [s] (default 10)')
    p.add_argument('--only', nargs='+', choices=tuple(PERIODS), default=list(PERIODS))
    args = p.parse_args(argv)
    if hasattr(os, 'sched_setaffinity'):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    import rclpy

    from diffbot_interception.testing.domains import next_domain
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init(domain_id=next_domain())
    print(f'load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)')
    print(f'{"follower":9} {"period":>7} {"calls":>6} {"p50":>8} {"p99":>8} {"max":>8} '
          f'{"cpu p50":>8} {"cpu p99":>8} {"overran":>8}  fits  off-path')
    try:
        for name in args.only:
            r = measure(name, args.seconds)
            print(f'{r["name"]:9} {r["period_us"]:5.0f}us {r["calls"]:6d} {r["p50"]:6.1f}us '
                  f'{r["p99"]:6.1f}us {r["max"]:6.0f}us {r["cpu_p50"]:6.1f}us {r["cpu_p99"]:6.1f}us '
                  f'{100 * r["overran"]:7.2f}%  {"yes" if r["fits"] else "NO ":4}  {r["off_path"]:+.3f} m',
                  flush=True)
    finally:
        rclpy.try_shutdown()
    print(f'load average after: {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
    main()

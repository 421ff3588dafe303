"""Recorder benchmark: highest drop-free Odometry rate, bag size per simulated second.

1. Sustained rate: the real recorder node (own process) and a publisher process over
   Fast DDS (ROS_DOMAIN_ID 90, localhost). The publisher ramps ``RATES`` [msg/s], each
   for ``STEP_S`` seconds on its own topic (reliable, depth 1000, pre-serialized
   Odometry); the recorder is then stopped with SIGINT and the bag counted. The
   figure is the highest rate up to which every step's bag holds every published
   message (and the publisher kept at least 95 % of the asked rate); when the whole
   ramp passes it is a lower bound. Measured twice: one file, and split every
   ``SPLIT_SIZE`` bytes (``recorder.max_bag_size``), so the cost of splitting shows.
2. Bag size: ``BagWriter`` offline, the graph's mix at 1 kHz each (``/odom``,
   ``/reference``, ``/tracking_error``, ``/cmd_vel``, ``/wheel_states``,
   ``/perturbation``, ``/clock``) with circle-trajectory values, for ``SIM_S``
   simulated seconds, per compression.

Run ``python benchmarks/bench_recorder.py``; :func:`run` returns the figures.
"""
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time

RATES = (1000, 2000, 4000, 8000, 12000, 16000, 24000, 32000)
STEP_S = 2.0
SIM_S = 10.0
from diffbot_interception.testing.domains import claim  # noqa: E402

DOMAIN = claim()[0]   # a domain id no other process holds
RATE_TARGET = 1000      # the plant's /odom rate [msg/s]
SIZE_TARGET = 1.0e6     # [bytes per simulated second] at default compression
SPLIT_SIZE = 1_000_000  # [bytes] small on purpose: a split about every second of the ramp

_PUBLISHER = r'''
import json, sys, time
import rclpy
from rclpy.duration import Duration
from rclpy.serialization import serialize_message
from nav_msgs.msg import Odometry
rates, step = [int(r) for r in sys.argv[1].split(',')], float(sys.argv[2])
rclpy.init()
node = rclpy.create_node('bench_publisher')
pubs = {r: node.create_publisher(Odometry, f'/bench_odom_{r}', 1000) for r in rates}
payloads = []
for i in range(1000):
    m = Odometry(child_frame_id='base_link')
    m.header.frame_id = 'odom'
    m.pose.pose.position.x = i * 1e-3
    payloads.append(serialize_message(m))
end = time.monotonic() + 20
while any(p.get_subscription_count() == 0 for p in pubs.values()) and time.monotonic() < end:
    time.sleep(0.02)
time.sleep(0.5)
result = {}
for rate in rates:
    pub, n = pubs[rate], int(rate * step)
    start = time.monotonic()
    for i in range(n):
        pub.publish(payloads[i % 1000])
        ahead = start + (i + 1) / rate - time.monotonic()
        if ahead > 0.0005:
            time.sleep(ahead)
    elapsed = time.monotonic() - start
    pub.wait_for_all_acked(Duration(seconds=5))
    result[rate] = {'published': n, 'achieved': n / elapsed}
    time.sleep(0.3)
print('RESULT ' + json.dumps(result), flush=True)
'''


def _env():
    return dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                PYTHONUNBUFFERED='1')


def measure_rates(rates=RATES, step_s=STEP_S, params=()):
    """``({rate: (published, recorded, achieved rate [msg/s])}, files)`` from a real graph.

    ``params``: extra recorder parameters ``name:=value``; ``files``: MCAP files written.
    """
    from diffbot_interception.bag.reader import mcap_files, topic_counts
    with tempfile.TemporaryDirectory() as tmp:
        bag = os.path.join(tmp, 'bag')
        extra = [arg for p in params for arg in ('-p', p)]
        recorder = subprocess.Popen(
            [sys.executable, '-m', 'diffbot_interception.nodes.recorder_node', '--ros-args',
             '-p', f'bag_path:={bag}', *extra], env=_env(), stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
        try:
            out = subprocess.run(
                [sys.executable, '-c', _PUBLISHER, ','.join(map(str, rates)), str(step_s)],
                env=_env(), capture_output=True, text=True, timeout=60 + 3 * len(rates) * step_s)
            time.sleep(0.5)
        finally:
            recorder.send_signal(signal.SIGINT)
            try:
                recorder.wait(timeout=30)
            except subprocess.TimeoutExpired:
                recorder.kill()
                recorder.wait()
        line = next((ln for ln in out.stdout.splitlines() if ln.startswith('RESULT ')), None)
        if line is None:
            raise RuntimeError(f'benchmark publisher failed:\n{out.stdout}\n{out.stderr}')
        published = json.loads(line[len('RESULT '):])
        counts, files = topic_counts(bag), len(mcap_files(bag))
    return {int(r): (v['published'], counts.get(f'/bench_odom_{r}', 0), v['achieved'])
            for r, v in published.items()}, files


def _graph_messages(k, dt):
    """One step of synthetic graph messages at ``t = k dt`` (circle of radius 4 m)."""
    from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    t = k * dt
    sec, nsec = divmod(int(round(t * 1e9)), 10**9)
    ref, odom = Odometry(child_frame_id='base_link'), Odometry(child_frame_id='base_link')
    for msg, r, lag in ((ref, 4.0, 0.0), (odom, 4.0 + 0.3 * math.exp(-t), 0.05)):
        msg.header.frame_id, msg.header.stamp.sec, msg.header.stamp.nanosec = 'odom', sec, nsec
        th = t - lag + math.pi / 2
        msg.pose.pose.position.x, msg.pose.pose.position.y = r * math.cos(t), r * math.sin(t)
        quat = msg.pose.pose.orientation
        quat.z, quat.w = math.sin(th / 2), math.cos(th / 2)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = 4.0, 1.0
    err = PoseStamped()
    err.header.frame_id, err.header.stamp.sec, err.header.stamp.nanosec = 'base_link', sec, nsec
    err.pose.position.x, err.pose.position.y = 0.3 * math.exp(-t), -0.1 * math.exp(-2 * t)
    cmd = Twist()
    cmd.linear.x, cmd.angular.z = 4.0 + 0.2 * math.sin(7 * t), 1.0 + 0.1 * math.cos(5 * t)
    wheels = JointState(name=['left_wheel', 'right_wheel'], position=[t * 120.0, t * 146.0],
                        velocity=[120.0, 146.0], effort=[0.3 * math.sin(t), 0.31 * math.cos(t)])
    wheels.header.stamp.sec, wheels.header.stamp.nanosec = sec, nsec
    pert = TwistStamped()
    pert.header.stamp.sec, pert.header.stamp.nanosec = sec, nsec
    pert.twist.linear.x = 4 * math.sin(2 * t - math.pi) if 3.0 <= t <= 4.0 else 0.0
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = sec, nsec
    return {'/reference': ref, '/odom': odom, '/tracking_error': err, '/cmd_vel': cmd,
            '/wheel_states': wheels, '/perturbation': pert, '/clock': clock}


def measure_bag_size(compression, sim_s=SIM_S, dt=1e-3, max_file_size=0):
    """(bytes per simulated second, messages written per wall second) offline."""
    from rclpy.serialization import serialize_message

    from diffbot_interception.bag.writer import BagWriter
    steps = int(round(sim_s / dt))
    encoded = []
    for k in range(steps):
        encoded.append({t: serialize_message(m) for t, m in _graph_messages(k, dt).items()})
    types = {t: f'{type(m).__module__.split(".")[0]}/msg/{type(m).__name__}'
             for t, m in _graph_messages(0, dt).items()}
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        with BagWriter(os.path.join(tmp, 'bag'), compression=compression,
                       max_file_size=max_file_size) as writer:
            for name, type_str in types.items():
                writer.add_topic(name, type_str)
            t0 = time.time_ns()
            for k, step in enumerate(encoded):
                for topic, data in step.items():
                    writer.write(topic, data, t0 + int(k * dt * 1e9))
        elapsed = time.perf_counter() - start
        size = sum(os.path.getsize(os.path.join(tmp, 'bag', f)) for f in writer.files)
    return size / sim_s, steps * len(types) / elapsed


def _drop_free(rates):
    """Highest rate up to which every step was recorded whole (and the publisher kept up)."""
    best = 0
    for rate, (pub, rec, achieved) in sorted(rates.items()):
        if rec != pub or achieved < 0.95 * rate:
            break
        best = rate  # sustained: this rate and every lower one without a drop
    return best


def run():
    """Measure, print and return the figures as ``[{name, value, unit, target, meets}]``."""
    figures = []
    for label, params in (('', ()), (f', split every {SPLIT_SIZE} B',
                                     (f'recorder.max_bag_size:={SPLIT_SIZE}',))):
        rates, files = measure_rates(params=params)
        best = _drop_free(rates)
        if best == max(rates):
            print(f'  (every rate of the ramp passed: {best} msg/s is a lower bound)')
        for rate, (pub, rec, achieved) in sorted(rates.items()):
            print(f'  Odometry {rate:5d} msg/s asked, {achieved:7.0f} achieved: '
                  f'{rec}/{pub} recorded')
        print(f'  {files} MCAP file(s) written')
        figures.append({'name': f'recorder max drop-free Odometry rate{label}', 'value': best,
                        'unit': 'msg/s', 'target': f'>= {RATE_TARGET}',
                        'meets': best >= RATE_TARGET})
    for compression in ('zstd', 'lz4', 'none'):
        per_s, throughput = measure_bag_size(compression)
        name = f'bag size per simulated second ({compression}, 7 topics at 1 kHz)'
        default = compression == 'zstd'
        figures.append({'name': name, 'value': round(per_s), 'unit': 'bytes/sim-s',
                        'target': f'<= {SIZE_TARGET:.0f}' if default else None,
                        'meets': per_s <= SIZE_TARGET if default else None})
        figures.append({'name': f'offline BagWriter throughput ({compression})',
                        'value': round(throughput), 'unit': 'msg/s', 'target': None,
                        'meets': None})
    _, throughput = measure_bag_size('zstd', max_file_size=SPLIT_SIZE // 10)
    figures.append({'name': f'offline BagWriter throughput (zstd, split every '
                            f'{SPLIT_SIZE // 10} B)', 'value': round(throughput),
                    'unit': 'msg/s', 'target': None, 'meets': None})
    for fig in figures:
        print(f"{fig['name']}: {fig['value']} {fig['unit']}"
              + (f" (target {fig['target']}: {'met' if fig['meets'] else 'NOT met'})"
                 if fig['target'] else ''))
    return figures


if __name__ == '__main__':
    run()

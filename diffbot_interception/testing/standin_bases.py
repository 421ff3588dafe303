"""Two stand-in robot bases unlike our models (issue 22 item 4), written from their descriptions.

Neither is our plant, nor a first-order lag per body channel: each turns the body command
into wheel (side) commands, runs a velocity loop per side, and makes the body move from
what the sides do, on a 1 ms grid with explicit Euler; 50 Hz odometry with noise.

- ``skid``: a four-wheel skid-steer (Husky-like, track B = 0.55 m). Each side's motors are a
  discrete velocity loop (time constant 0.07 s, 25 ms transport delay, limit 1.0 m/s). The
  ground slips: the yaw rate is (v_R - v_L) / B_eff with the effective track width of
  Mandow et al. 2007 (B_eff = chi B); chi relaxes during a turn from CHI_START to CHI_END
  with SLIP_TAU (the tyres' scrub builds up, so the rate creeps up during a step): yaw rate
  0.31-0.44 of its command.  The longitudinal slip takes 4 % of v.  Its effect none of our
  models has: a left/right asymmetry (the right side's motors deliver 6 % more than the
  left's), so turning in place also drives it forwards, and driving straight turns it.
- ``gain``: a differential robot whose driver applies 0.7 of the commanded v and 0.5 of the
  commanded omega (a wrong wheel radius and track width in its firmware), a side velocity
  loop of 0.06 s and 20 ms delay; its effect none of our models has: a Coulomb friction
  deadband: a side whose commanded speed is below DEADBAND [m/s] does not move.

Run as a process (the graph tests)::

    python standin_bases.py skid|gain [--seed N] [--truth FILE] [--ros-args -r cmd_vel:=/husky/cmd_vel ...]

``--truth FILE`` writes the true pose beside each odometry message (stamp [s], x, y, theta;
CSV), as a physics engine's ground-truth plugin does: the path error of the robot itself,
under the odometry's noise.

:func:`simulate_offline` gives the same dynamics on recorded commands (no ROS).
"""
import argparse
import collections
import math
import sys

import numpy as np

H = 1e-3  # [s] grid
ODOM_RATE = 50.0  # [Hz]
NOISE = {'v': 0.01, 'w': 0.02, 'xy': 0.002, 'theta': 0.004}  # [m/s, rad/s, m, rad] std
TRACK = 0.55  # [m] the skid-steer's track width (wheel centre to wheel centre)
CHI_START, CHI_END, SLIP_TAU = 3.2, 2.25, 0.6  # effective track width factors, [s]
LONG_SLIP = 0.04  # share of v lost to longitudinal slip
ASYM = 0.06  # right side delivers 1 + ASYM/2, left 1 - ASYM/2
DEADBAND = 0.02  # [m/s] the gain robot's sides do not move below this command
BASES = {
    'skid': dict(tau=0.07, delay=0.025, side_max=1.0, track=TRACK),
    'gain': dict(tau=0.06, delay=0.02, side_max=1.2, track=0.4, k_v=0.7, k_w=0.5),
}


class Base:
    """One base's state on the grid; :meth:`step` advances it by H under body command (v, w)."""

    def __init__(self, kind):
        self.kind, self.p = kind, BASES[kind]
        self.queue = collections.deque([(0.0, 0.0)] * int(round(self.p['delay'] / H)))
        self.side = [0.0, 0.0]  # (right, left) achieved side speeds [m/s]
        self.chi = CHI_START
        self.pose = [0.0, 0.0, 0.0]
        self.v = self.w = 0.0

    def _side_commands(self, v, w):
        p = self.p
        if self.kind == 'gain':  # the firmware's wrong geometry: 0.7 v, 0.5 omega
            v, w = p['k_v'] * v, p['k_w'] * w
        half = 0.5 * p['track'] * w
        right, left = v + half, v - half
        if self.kind == 'gain':
            right, left = (0.0 if abs(s) < DEADBAND else s for s in (right, left))
        lim = p['side_max']
        return max(-lim, min(lim, right)), max(-lim, min(lim, left))

    def step(self, v_cmd, w_cmd):
        self.queue.append(self._side_commands(v_cmd, w_cmd))
        target = self.queue.popleft()
        a = H / self.p['tau']
        for i in range(2):
            self.side[i] += a * (target[i] - self.side[i])
        right, left = self.side
        if self.kind == 'skid':
            right, left = right * (1.0 + 0.5 * ASYM), left * (1.0 - 0.5 * ASYM)
            turning = abs(right - left) > 0.05
            self.chi += (H / SLIP_TAU) * ((CHI_END if turning else CHI_START) - self.chi)
            v = (1.0 - LONG_SLIP) * 0.5 * (right + left)
            w = (right - left) / (self.chi * self.p['track'])
        else:
            v, w = 0.5 * (right + left), (right - left) / self.p['track']
        x, y, th = self.pose
        self.pose = [x + v * math.cos(th) * H, y + v * math.sin(th) * H, th + w * H]
        self.v, self.w = v, w


def simulate_offline(kind, t_cmd, v_cmd, w_cmd, seed=0, end=None):
    """Odometry dict (t, x, y, theta, v, w) of base ``kind`` driven by held commands."""
    rng = np.random.default_rng(seed)
    base = Base(kind)
    end = t_cmd[-1] + 1.0 if end is None else end
    n = int(round(end / H))
    every = int(round(1.0 / (ODOM_RATE * H)))
    rows, j = [], 0
    for i in range(n):
        t = i * H
        while j + 1 < len(t_cmd) and t_cmd[j + 1] <= t:
            j += 1
        u = (v_cmd[j], w_cmd[j]) if t >= t_cmd[0] else (0.0, 0.0)
        base.step(*u)
        if i % every == 0:
            nz = rng.standard_normal(5)
            rows.append((t + H, base.pose[0] + NOISE['xy'] * nz[0],
                         base.pose[1] + NOISE['xy'] * nz[1], base.pose[2] + NOISE['theta'] * nz[2],
                         base.v + NOISE['v'] * nz[3], base.w + NOISE['w'] * nz[4]))
    a = np.array(rows)
    return {k: a[:, c] for c, k in enumerate(('t', 'x', 'y', 'theta', 'v', 'w'))}


def main():
    import time

    import rclpy
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    p = argparse.ArgumentParser()
    p.add_argument('kind', choices=sorted(BASES))
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--truth', default='', help='CSV file of the true pose at each odometry stamp')
    args = p.parse_args(rclpy.utilities.remove_ros_args(sys.argv)[1:])
    rclpy.init(args=sys.argv)
    node = Node(f'{args.kind}_base')
    base, rng = Base(args.kind), np.random.default_rng(args.seed)
    state = {'cmd': (0.0, 0.0), 't': time.monotonic()}
    qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    truth = open(args.truth, 'w', buffering=1) if args.truth else None

    def on_cmd(msg):
        state['cmd'] = (msg.twist.linear.x, msg.twist.angular.z)

    pub = node.create_publisher(Odometry, 'odom', qos)
    node.create_subscription(TwistStamped, 'cmd_vel', on_cmd, qos)

    def on_timer():
        now = time.monotonic()
        while state['t'] + H <= now:
            base.step(*state['cmd'])
            state['t'] += H
        nz = rng.standard_normal(5)
        m = Odometry()
        m.header.stamp = node.get_clock().now().to_msg()
        m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
        th = base.pose[2] + NOISE['theta'] * nz[2]
        m.pose.pose.position.x = base.pose[0] + NOISE['xy'] * nz[0]
        m.pose.pose.position.y = base.pose[1] + NOISE['xy'] * nz[1]
        m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(th / 2), math.cos(th / 2)
        m.twist.twist.linear.x = base.v + NOISE['v'] * nz[3]
        m.twist.twist.angular.z = base.w + NOISE['w'] * nz[4]
        pub.publish(m)
        if truth is not None:
            truth.write(f'{m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec:.6f},'
                        f'{base.pose[0]:.6f},{base.pose[1]:.6f},{base.pose[2]:.6f}\n')

    node.create_timer(1.0 / ODOM_RATE, on_timer)
    from diffbot_interception.testing.standin import spin_until_stopped
    return spin_until_stopped(node)


if __name__ == '__main__':
    sys.exit(main())

"""Fault injection: malformed inputs, a dead driver, a final zero on SIGINT, a killed recorder.

Real processes over Fast DDS; the test process plays the other side of the graph.  In
conftest's SERIAL group (input timeouts and stale-command windows are wall time); bad
params and the lockstep faults (nothing timed) are in test_faults_lockstep.py.
"""
import math
import signal
import subprocess
import sys
import time

import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry

from diffbot_interception.core.params import dump_config, load_config
from diffbot_interception.testing.rosgraph import Listener, next_domain, start_node
from diffbot_interception.testing.standin import error_msg, odom_msg, set_stamp

QOS = 100
# real processes over DDS: seconds alone, several times that on a loaded 2-core machine
pytestmark = pytest.mark.timeout(150)


@pytest.fixture
def controller(tmp_path):
    """controller_node alone in realtime mode; yields (listener, process, cmds, log path)."""
    domain = next_domain()
    cfg = load_config(None, {'ros.mode': 'realtime', 'scenario.dt_control': 0.01,
                             'ros.input_timeout': 0.2, 'strategy.name': 'reference',
                             'ros.stale_zero_duration': 30.0})  # zero through every bad phase
    params = tmp_path / 'params.yaml'
    dump_config(cfg, params)
    log = tmp_path / 'controller.log'
    proc = start_node('controller_node', domain, params, log=log)
    lis = Listener(domain)
    try:
        cmds = []
        lis.node.create_subscription(TwistStamped, 'cmd_vel', lambda m: cmds.append(
            (time.monotonic(), m.twist.linear.x, m.twist.angular.z)), QOS)
        lis.err_pub = lis.node.create_publisher(PoseStamped, 'tracking_error', QOS)
        lis.ref_pub = lis.node.create_publisher(Odometry, 'reference', QOS)
        assert lis.spin_for(15.0, until=lambda: len(cmds) > 5), f'fewer than 6 commands: {log.read_text()}'
        assert cmds, f'controller never published: {log.read_text()}'
        yield lis, proc, cmds, log
    finally:
        proc.stop(timeout=10)
        lis.close()


def _feed(lis, seconds, rate, make):
    """Publish make(t_wall) -> (err msg or None, ref msg or None) at ``rate`` [Hz]."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        err, ref = make(time.time())
        if ref is not None:
            lis.ref_pub.publish(ref)
        if err is not None:
            lis.err_pub.publish(err)
        lis.spin_for(1.0 / rate)


def _window(cmds, t0, t1):
    return [c for c in cmds if t0 <= c[0] < t1]


def test_malformed_inputs_never_reach_cmd_vel(controller):
    lis, proc, cmds, log = controller
    good = lambda t: (error_msg(t, 0.1, 0.05, 0.02), odom_msg(t, v=4.0, w=1.0))  # noqa: E731
    phases = [
        ('good', 0.6, 100, good),
        ('nan', 0.6, 100, lambda t: (error_msg(t, math.nan, 0.0, 0.0), odom_msg(t, v=4.0, w=1.0))),
        ('good', 0.4, 100, good),
        ('inf', 0.6, 100, lambda t: (error_msg(t, 0.1, 0.0, 0.0), odom_msg(t, v=math.inf, w=1.0))),
        ('good', 0.4, 100, good),
        ('huge', 0.6, 100, lambda t: (error_msg(t, 1e300, -1e300, 3.0), odom_msg(t, v=1e300, w=1e300))),
        ('zero_stamp', 0.6, 100, lambda t: (error_msg(0.0, 0.1, 0.0, 0.0), odom_msg(0.0, v=4.0, w=1.0))),
        ('backward', 0.6, 100, lambda t: (error_msg(t - 100, 0.1, 0, 0), odom_msg(t - 100, v=4, w=1))),
        ('burst', 0.4, 1000, good),
        ('duplicate', 0.4, 100, lambda t: (error_msg(int(t), 0.1, 0, 0), odom_msg(int(t), v=4, w=1))),
        ('good', 0.5, 100, good),
    ]
    marks = []
    for name, seconds, rate, make in phases:
        marks.append((name, time.monotonic()))
        _feed(lis, seconds, rate, make)
    marks.append(('end', time.monotonic()))
    assert proc.poll() is None, 'the controller crashed:\n' + log.read_text()
    assert all(math.isfinite(v) and math.isfinite(w) for _, v, w in cmds)
    starts = dict((n, t) for n, t in marks[::-1])  # first occurrence of each phase
    for bad in ('nan', 'inf', 'zero_stamp', 'backward'):
        t0 = starts[bad]
        nxt = marks[[n for n, _ in marks].index(bad) + 1][1]
        late = _window(cmds, t0 + 0.35, nxt)  # after input_timeout plus delivery slack
        assert late and all(v == 0.0 and w == 0.0 for _, v, w in late), bad
    # huge but finite inputs are accepted; the law's output overflows (v ~ -1e300, w NaN)
    # and the safe-command step sends zero instead: right after a phase that tracked
    names = [n for n, _ in marks]
    i_huge = names.index('huge')
    before = _window(cmds, marks[i_huge - 1][1] + 0.2, marks[i_huge][1])
    assert before and any(v != 0.0 for _, v, _ in before), 'no tracking before the huge phase'
    huge = _window(cmds, marks[i_huge][1] + 0.2, marks[i_huge + 1][1])
    assert huge and all(v == 0.0 and w == 0.0 for _, v, w in huge), huge[:5]
    final = _window(cmds, marks[-2][1] + 0.2, marks[-1][1])
    assert final and any(v != 0.0 for _, v, _ in final), 'tracking did not resume'
    text = log.read_text()
    assert 'ignored' in text and 'zero command' in text
    assert 'control law gave a non-finite command: zero sent' in text
    assert text.count('\n') < 60, 'warnings are not throttled'


def test_sigint_sends_a_final_zero(controller):
    lis, proc, cmds, _ = controller
    _feed(lis, 0.5, 100, lambda t: (error_msg(t, 0.3, 0.1, 0.1), odom_msg(t, v=4.0, w=1.0)))
    assert cmds[-1][1] != 0.0
    t_sig = time.monotonic()
    proc.send_signal(signal.SIGINT)
    assert lis.spin_for(5.0, until=lambda: proc.poll() is not None), 'the controller did not end on SIGINT'
    lis.spin_for(0.5)
    assert proc.returncode == 0
    after = [c for c in cmds if c[0] >= t_sig]
    assert after and after[-1][1:] == (0.0, 0.0)


class StandInDriver:
    """A robot driver written here, not the plant node: its own model and parameters.

    A unicycle whose wheel speeds follow the command through a first-order lag of
    ``tau`` [s] (a different, simpler robot than the paper's torque-level plant),
    integrated on the wall clock; it publishes /odom at 100 Hz unless paused.
    """

    def __init__(self, lis, pose=(6.0, 2.0, math.pi), tau=0.03):
        self.lis, self.tau = lis, tau
        self.x, self.y, self.th = pose
        self.v = self.w = 0.0
        self.cmd = (0.0, 0.0)
        self.paused = False
        self.cmds, self.errors = [], []
        self.last = time.time()
        node = lis.node
        node.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd, QOS)
        node.create_subscription(PoseStamped, 'tracking_error', lambda m: self.errors.append(
            (time.time(), m.pose.position.x, m.pose.position.y)), QOS)
        self.pub = node.create_publisher(Odometry, 'odom', QOS)
        node.create_timer(0.01, self._step)

    def _on_cmd(self, msg):
        self.cmd = (msg.twist.linear.x, msg.twist.angular.z)
        self.cmds.append((time.time(), *self.cmd))

    def _step(self):
        now = time.time()
        dt, self.last = now - self.last, now
        a = min(1.0, dt / self.tau)
        self.v += a * (self.cmd[0] - self.v)
        self.w += a * (self.cmd[1] - self.w)
        self.x += self.v * math.cos(self.th) * dt
        self.y += self.v * math.sin(self.th) * dt
        self.th += self.w * dt
        if self.paused:
            return
        m = Odometry()
        set_stamp(m.header, now)
        m.pose.pose.position.x, m.pose.pose.position.y = self.x, self.y
        m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(self.th / 2), math.cos(self.th / 2)
        m.twist.twist.linear.x, m.twist.twist.angular.z = self.v, self.w
        self.pub.publish(m)


def test_no_plant_real_driver_closes_the_loop_and_survives_odometry_loss(tmp_path):
    from diffbot_interception.testing.rosgraph import start_bringup
    domain = next_domain()
    out = tmp_path / 'run'
    with Listener(domain) as lis:
        driver = StandInDriver(lis)
        with start_bringup(out, '--no-plant', '--duration', '9', '--strategy', 'reference',
                           '--set', 'scenario.dt_control=0.01', domain=domain) as proc:
            while not (out / 'params.yaml').exists():
                lis.spin_for(0.1)
            t0 = load_config(out / 'params.yaml').ros.start_time
            lis.spin_for(t0 + 5.0 - time.time())           # converge for 5 s
            driver.paused = True
            t_pause = time.time()
            lis.spin_for(1.0)                                # the driver is dead for 1 s
            driver.paused = False
            t_resume = time.time()
            assert lis.spin_for(60.0, until=lambda: proc.poll() is not None), 'bringup did not end'
            _, err = proc.communicate(timeout=30)
            assert proc.returncode == 0, err
    converged = [abs(x) + abs(y) for t, x, y in driver.errors if t0 + 4.0 <= t < t_pause]
    assert converged and max(converged) < 0.2, 'the loop with the stand-in driver did not converge'
    dead = [c for c in driver.cmds if t_pause + 0.35 <= c[0] < t_resume]
    assert dead and all(v == 0.0 and w == 0.0 for _, v, w in dead), 'commands went on without odometry'
    assert 'zero command' in ''.join(p.read_text() for p in (out / 'logs').glob('*.log'))
    back = [abs(x) + abs(y) for t, x, y in driver.errors if t_resume + 1.5 <= t < t0 + 9.0]
    assert back and max(back) < 0.2, 'tracking did not resume after odometry came back'


def test_killed_recorder_stops_the_run_and_its_bag_is_repairable(tmp_path):
    from mcap_ros2.reader import read_ros2_messages

    from diffbot_interception.testing.rosgraph import gone, start_bringup, wait_for_logs, wait_until
    out = tmp_path / 'run'
    mcap = out / 'bag' / 'bag_0.mcap'
    with start_bringup(out, '--processes', '--duration', '60') as proc:
        wait_for_logs(out, ['plant'])
        # a few chunks are on disk
        wait_until(lambda: mcap.exists() and mcap.stat().st_size > 200_000, 60, 'a bag of 200 kB')
        children = proc.nodes()
        children['recorder'].kill()
        _, err = proc.communicate(timeout=10)
        assert proc.returncode == 1 and "node 'recorder' exited" in err
        assert gone(children.values())
    rep = subprocess.run([sys.executable, '-m', 'diffbot_interception.tools.cli', 'bag-repair',
                          str(out / 'bag')], capture_output=True, text=True, timeout=60)
    assert rep.returncode == 0, rep.stderr
    odom = [m.ros_msg for m in read_ros2_messages(str(out / 'bag' / 'bag_0.mcap'), topics=['/odom'])]
    assert len(odom) > 100, 'the complete chunks before the kill were lost'
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in odom]
    steps = sorted(set(round(s / 1e6) for s in stamps))
    assert steps == list(range(steps[0], steps[0] + len(steps))), 'a step is missing before the kill'
    assert (out / 'bag' / 'metadata.yaml').exists()


def _start_node(tmp_path, module, overrides, domain):
    cfg = load_config(None, {'ros.mode': 'realtime', 'scenario.dt_control': 0.01,
                             'scenario.duration': 60.0, **overrides})
    params = tmp_path / f'{module}.yaml'
    dump_config(cfg, params)
    log = tmp_path / f'{module}.log'
    return start_node(module, domain, params, log=log), log


def test_plant_drops_malformed_cmd_vel_and_brakes_when_it_stops(tmp_path):
    domain = next_domain()
    proc, log = _start_node(tmp_path, 'plant_node', {'ros.cmd_vel_timeout': 0.3}, domain)
    lis = Listener(domain)
    odom = []
    lis.node.create_subscription(Odometry, 'odom', lambda m: odom.append(
        (time.monotonic(), m.pose.pose.position.x, m.pose.pose.position.y, m.twist.twist.linear.x)), QOS)
    pub = lis.node.create_publisher(TwistStamped, 'cmd_vel', QOS)

    def send(v, w, t=None, n=1):
        for _ in range(n):
            m = TwistStamped()
            set_stamp(m.header, time.time() if t is None else t)
            m.twist.linear.x, m.twist.angular.z = v, w
            pub.publish(m)
    try:
        assert lis.spin_for(20.0, until=lambda: len(odom) > 20), \
            f'fewer than 21 odometry messages: {log.read_text()}'
        assert odom, log.read_text()
        phases = [(1.0, 0.5, None, 1), (math.nan, 0.0, None, 1), (0.0, math.inf, None, 1),
                  (-math.inf, math.nan, None, 1), (1.0, 0.5, 0.0, 1), (1.0, 0.5, None, 10),
                  (1e6, -1e6, None, 1)]
        for v, w, t, n in phases:
            end = time.monotonic() + 0.4
            while time.monotonic() < end:
                send(v, w, t, n)
                lis.spin_for(0.01)
        t_stop = time.monotonic()
        lis.spin_for(1.5)  # no command at all: cmd_vel_timeout brakes the robot
        assert proc.poll() is None, 'the plant crashed:\n' + log.read_text()
    finally:
        proc.stop(timeout=10)
        lis.close()
    assert all(math.isfinite(x) and math.isfinite(y) and math.isfinite(v) for _, x, y, v in odom)
    braked = [v for t, _, _, v in odom if t > t_stop + 1.0]
    assert braked and abs(braked[-1]) < 1e-3, 'the plant did not brake after cmd_vel stopped'
    text = log.read_text()
    assert 'non-finite /cmd_vel dropped' in text and 'braking to zero' in text


PAIR_PERIOD = 0.01  # [s] between the /reference + /odom pairs sent to the error transform


def test_error_transform_drops_malformed_odometry_and_reference(tmp_path):
    domain = next_domain()
    proc, log = _start_node(tmp_path, 'error_transform_node', {}, domain)
    lis = Listener(domain)
    errors = []
    lis.node.create_subscription(PoseStamped, 'tracking_error', lambda m: errors.append(
        (m.pose.position.x, m.pose.position.y, m.pose.orientation.z, m.pose.orientation.w)), QOS)
    odom_pub = lis.node.create_publisher(Odometry, 'odom', QOS)
    ref_pub = lis.node.create_publisher(Odometry, 'reference', QOS)
    bad = [math.nan, math.inf, -math.inf, 1e300]
    try:
        node = lis.node  # the node up and matched (its readers and writer seen here), then
        # 0.5 s for its writer to match this reader in its process (it was a fixed 3 s)
        matched = lambda: (node.count_subscribers('/odom') >= 1  # noqa: E731
                           and node.count_subscribers('/reference') >= 1
                           and node.count_publishers('/tracking_error') >= 1)
        assert lis.spin_for(30.0, until=matched), 'the error transform never matched:\n' + \
            log.read_text()
        lis.spin_for(0.5)
        # 100 Hz pairs, spinning between them (lis.spin_for(0.005) spun 20 ms slices: about
        # 24 ms a pair, 7 s for the 300)
        t_next = time.monotonic()
        for i in range(300):
            t = time.time()
            x = bad[i % 4] if i % 3 == 0 else 1.0
            ref_pub.publish(odom_msg(t if i % 7 else 0.0, 4.0, x if i % 5 == 0 else 0.0, 1.5, 4.0, 1.0))
            odom_pub.publish(odom_msg(t, x, 2.0, math.pi))
            t_next += PAIR_PERIOD
            while (left := t_next - time.monotonic()) > 0.0:
                lis.executor.spin_once(timeout_sec=left)
        lis.spin_for(0.5)
        assert proc.poll() is None, 'the error transform crashed:\n' + log.read_text()
    finally:
        proc.stop(timeout=10)
        lis.close()
    # one tracking error per /odom with a finite pose (225 of the 300), none for the others;
    # a finite 1e300 position is no reason to drop a sample, and its error stays finite
    finite_odom = sum(1 for i in range(300) if i % 3 or math.isfinite(bad[i % 4]))
    assert 0.5 * finite_odom <= len(errors) <= finite_odom, (len(errors), log.read_text())
    nonfinite = [e for e in errors if not all(math.isfinite(c) for c in e)]
    assert not nonfinite, nonfinite[:5]
    assert any(abs(e[0]) > 1e299 or abs(e[1]) > 1e299 for e in errors), 'the 1e300 odometry was dropped'
    assert 'non-finite /odom dropped' in log.read_text()

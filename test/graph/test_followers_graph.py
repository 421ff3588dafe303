"""Nav2's path followers in the controller node, lockstep (issue 24 items 1 and 3).

Real bringup graphs (``--processes``: one process per node, Fast DDS, a domain of their own)
with the plant; the bags are read back with mcap_ros2 (testing/bags.py).  The scenario is a
slow circle the followers can follow: radius 1 m at v_d = 0.4 m/s (w_d = 0.4 rad/s), the
robot starting on it with the reference's heading, no perturbation, limits that act (v_max
below the followers' cruise speeds of 0.5 m/s).  A lone controller in lockstep gets a NaN
/odom from the test.

The cross-track bound, 0.1 m (a tenth of the radius): pure pursuit on a circle has no
steady offset (the arc through the robot and a carrot on the circle, tangent to the
robot's heading, is the circle itself), nor has Graceful's law once on its slow manifold;
what is left is the plant's velocity loop (k_v = 50 1/s: 20 ms lag), the 0.05 m chords
(sagitta 0.3 mm) and MPPI's sampling.  Measured here: RPP 0.005 m, Graceful 0.044 m,
MPPI 0.046 m.  The bound is 2.5 times the worst of them and 2.5 times below the followers'
``xy_goal_tolerance`` (0.25 m); a follower steering the wrong way or not at all leaves a
1 m circle by far more (at 0.4 m/s for 5 s, straight on: 1.2 m off).
"""
import math
import time

import numpy as np
import pytest
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import Float64MultiArray

from diffbot_interception.core.params import dump_config, load_config
from diffbot_interception.core.reference import build_reference
from diffbot_interception.nodes.topics import DATA_QOS, LATCHED_QOS
from diffbot_interception.testing.bags import assert_bag_odometry_is, odom_states, stamped_commands
from diffbot_interception.testing.rosgraph import Listener, next_domain, run_bringup, start_node
from diffbot_interception.testing.standin import odometry
from diffbot_interception.wire.messages import fill_plan

pytestmark = pytest.mark.timeout(240)
RADIUS, V_D = 1.0, 0.4
CIRCLE = {'scenario.trajectory': 'circle', 'scenario.v_d': V_D, 'scenario.w_d': V_D / RADIUS,
          'scenario.ref_x0': RADIUS, 'scenario.ref_y0': 0.0, 'scenario.ref_theta0': math.pi / 2,
          'scenario.x0': RADIUS, 'scenario.y0': 0.0, 'scenario.theta0': math.pi / 2,
          'perturbation.enabled': False}
LIMITS = {'limits.v_max': 0.45, 'limits.w_max': 0.8, 'limits.a_max': 2.0, 'limits.alpha_max': 4.0}
DT = {'rpp': 0.01, 'graceful': 0.01, 'mppi': 0.02}  # [s] MPPI at 50 Hz, as Nav2 runs it
DURATION = 5.0
BOUND = 0.1  # [m] cross-track, see the module docstring


def _sets(overrides) -> list:
    return ['--set', *(f'{k}={str(v).lower() if isinstance(v, bool) else v}' for k, v in overrides.items())]


def _run(tmp_path_factory, name, tag=''):
    out = tmp_path_factory.mktemp(f'{name}{tag}') / 'run'
    proc = run_bringup(out, '--processes', '--no-figures', '--controller', name,
                       '--duration', DURATION, *_sets({**CIRCLE, **LIMITS, 'scenario.dt_control': DT[name]}))
    assert proc.returncode == 0, proc.stderr + proc.stdout
    return out


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    """One lockstep run per follower (made when first asked for)."""
    made = {}

    def get(name):
        if name not in made:
            made[name] = _run(tmp_path_factory, name)
        return made[name]
    return get


def cross_track(odom) -> np.ndarray:
    """Distance [m] of each recorded position to the geometric path, the circle of RADIUS."""
    return np.abs(np.hypot(odom[:, 0], odom[:, 1]) - RADIUS)


@pytest.mark.parametrize('name', ['rpp', 'graceful', 'mppi'])
def test_a_follower_keeps_the_robot_on_the_circle_within_the_limits(runs, name):
    out = runs(name)
    stamps, odom = odom_states(out / 'bag')
    steps = int(round(DURATION / DT[name]))
    assert len(stamps) >= steps, f'{len(stamps)} of {steps} steps recorded'
    assert np.isfinite(odom).all()
    err = cross_track(odom)
    assert err.max() < BOUND, f'{name}: cross-track {err.max():.3f} m at step {err.argmax()}'
    travelled = np.hypot(*np.diff(odom[:, :2], axis=0).T).sum()
    assert travelled > 0.5 * V_D * DURATION, f'{name} drove only {travelled:.2f} m'  # it followed
    cmds = stamped_commands(out / 'bag')
    vw = np.array([cmds[t] for t in sorted(cmds)])
    assert np.isfinite(vw).all()
    assert np.abs(vw[:, 0]).max() <= 0.45 + 1e-12 and np.abs(vw[:, 1]).max() <= 0.8 + 1e-12
    dt = DT[name]
    assert np.abs(np.diff(vw[:, 0])).max() <= 2.0 * dt + 1e-9, 'a_max exceeded'
    assert np.abs(np.diff(vw[:, 1])).max() <= 4.0 * dt + 1e-9, 'alpha_max exceeded'
    log = (out / 'logs' / 'controller.log').read_text()
    assert f'follower {name}: following' in log, log


def test_rpp_reaches_the_end_of_the_path_and_stops_there(runs):
    """RPP cruises faster than the reference (0.45 m/s against 0.4): the path, the reference's
    5 s of circle, ends before the run; GOAL_REACHED gives zero commands from then on."""
    out = runs('rpp')
    cfg = load_config(out / 'params.yaml')
    end = build_reference(cfg).tp
    from diffbot_interception.core.trajectories import reference_state
    gx, gy = reference_state(end, DURATION)[:2]
    _, odom = odom_states(out / 'bag')
    assert math.hypot(odom[-1, 0] - gx, odom[-1, 1] - gy) < cfg.rpp.xy_goal_tolerance
    log = (out / 'logs' / 'controller.log').read_text()
    assert 'follower rpp: goal reached' in log, log
    cmds = stamped_commands(out / 'bag')
    tail = [cmds[t] for t in sorted(cmds)][-20:]
    assert all(vw == (0.0, 0.0) for vw in tail), tail


@pytest.mark.parametrize('name', ['rpp', 'graceful', 'mppi'])
def test_lockstep_equals_the_offline_simulator(runs, name):
    """The node and the batch simulator call the same kernels on the same path
    (core.followers.plan_path) with MPPI seeded alike (sensing.seed): every odometry and
    every command of the lockstep run is the simulator's (MPPI: so it is deterministic)."""
    from diffbot_interception.core.simulate import simulate
    out = runs(name)
    cfg = load_config(out / 'params.yaml')
    sim = simulate(cfg)
    assert_bag_odometry_is(out / 'bag', sim.odom[0], cfg.scenario.dt_control, f'{name}: odometry deviates by')
    cmds = stamped_commands(out / 'bag')
    vw = np.array([cmds[t] for t in sorted(cmds)])[:len(sim.t)]
    assert np.abs(vw - sim.cmd[0][:len(vw)]).max() < 1e-9
    assert np.abs(vw).max() > 0.1, f'{name} hardly commanded anything'


def _odom_at(t_ns, pose):
    return odometry(t_ns, pose[:3], pose[3], pose[4])


def test_a_nan_odom_gets_a_zero_command_not_a_nan(tmp_path):
    """A lone controller (lockstep, RPP): steps 0-4 finite, step 5 NaN, steps 6-9 finite."""
    domain = next_domain()
    cfg = load_config(None, {**CIRCLE, 'ros.mode': 'lockstep', 'controller.name': 'rpp',
                             'scenario.dt_control': 0.01})
    params = tmp_path / 'controller.yaml'
    dump_config(cfg, params)
    cmds = {}
    with Listener(domain) as lis, start_node('controller_node', domain, params,
                                             log=tmp_path / 'controller.log') as proc:
        node = lis.node
        node.create_subscription(TwistStamped, 'cmd_vel', lambda m: cmds.setdefault(
            m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, (m.twist.linear.x, m.twist.angular.z)), 100)
        plan_pub = node.create_publisher(Float64MultiArray, 'reference_plan', LATCHED_QOS)
        odom_pub = node.create_publisher(Odometry, 'odom', DATA_QOS)
        plan = Float64MultiArray()
        fill_plan(plan, build_reference(cfg).tp, 0)
        plan_pub.publish(plan)
        assert lis.spin_for(60.0, until=lambda: odom_pub.get_subscription_count() > 0), \
            (tmp_path / 'controller.log').read_text()
        lis.spin_for(1.0)  # the latched plan reaches the controller
        for k in range(10):
            t_ns = k * 10_000_000
            pose = (math.nan,) * 5 if k == 5 else (RADIUS, 0.004 * k, math.pi / 2, 0.4, 0.4)
            deadline = time.monotonic() + 10.0
            while t_ns not in cmds and time.monotonic() < deadline:
                odom_pub.publish(_odom_at(t_ns, pose))  # as the plant re-sends a step
                lis.spin_for(0.1, until=lambda t_ns=t_ns: t_ns in cmds)
            assert t_ns in cmds, f'no answer to step {k}: ' + (tmp_path / 'controller.log').read_text()
        proc.stop()
    log = (tmp_path / 'controller.log').read_text()
    assert cmds[50_000_000] == (0.0, 0.0), cmds
    others = [cmds[k * 10_000_000] for k in range(10) if k != 5]
    assert all(math.isfinite(v) and math.isfinite(w) for v, w in others)
    assert all(v > 0.0 for v, _ in others), others  # it follows on either side of the NaN
    assert 'non-finite input: zero command' in log, log

"""Runtime parameters of the nodes, in process: what is live, what is refused, and that a
change acts from exactly the next sample (the graph tests in test_live_graph.py do the
same through the parameter services of running processes)."""
import math

import pytest
import rclpy
from rclpy.parameter import Parameter

from diffbot_interception.core.controllers import control, pack_controller
from diffbot_interception.core.spec import SPECS
from diffbot_interception.nodes.controller_node import ControllerNode
from diffbot_interception.nodes.error_transform_node import ErrorTransformNode
from diffbot_interception.nodes.plant_node import PlantNode
from diffbot_interception.nodes.reference_node import ReferenceNode
from diffbot_interception.testing.bags import lockstep_sample
from diffbot_interception.testing.rosgraph import next_domain

CLASSES = (ReferenceNode, ErrorTransformNode, ControllerNode, PlantNode)


@pytest.fixture
def ctx():
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain())
    nodes = []
    yield context, nodes
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown(context=context)


def _make(ctx, cls, **over):
    """A node in lockstep mode (a node's own default is realtime: these feed it samples)."""
    context, nodes = ctx
    over = {'ros.mode': 'lockstep', **over}
    node = cls(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in over.items()])
    nodes.append(node)
    return node


def test_descriptors_are_read_only_except_the_runtime_entries_a_node_applies(ctx):
    live = {}
    for cls in CLASSES:
        node = _make(ctx, cls)
        for spec in SPECS:
            if node.has_parameter(spec.name):
                desc = node.describe_parameter(spec.name)
                if not desc.read_only:
                    live.setdefault(spec.name, []).append(node.get_name())
                assert desc.read_only == ('read-only' in desc.description)
    assert live == {s.name: [_owner(s.section)] for s in SPECS if s.runtime}


def _owner(section):
    return {'strategy': 'error_transform', 'dynamics': 'plant'}.get(section, 'controller')


def _sample(node, t_ns, err=(0.3, -0.2, 0.1), twist=(4.0, 1.0)):
    """Feed the controller one lockstep sample; return the command it published."""
    sent = []
    node.publish = lambda stamp, v, w: sent.append((stamp, v, w))
    e, r = lockstep_sample(t_ns, err, twist)
    node.law._on_reference(r)
    node.law._on_error(e)
    assert len(sent) == 1 and sent[0][0] == t_ns
    return sent[0][1:]


def _expected(cfg, t, err=(0.3, -0.2, 0.1), twist=(4.0, 1.0)):
    return control(t, *err, *twist, pack_controller(cfg))[:2]


def test_a_change_acts_from_the_next_sample_and_calls_between_samples_apply_together(ctx):
    node = _make(ctx, ControllerNode)
    old = node.cfg
    assert _sample(node, 1_000_000) == pytest.approx(_expected(old, 1e-3), abs=1e-12)
    results = node.set_parameters([Parameter('fosmc.gains.interception', value=[20.0, 40.0])])
    results += node.set_parameters([Parameter('fosmc.phi', value=0.8)])
    assert all(r.successful for r in results)
    assert node.cfg is old and node.cp[4] == old.fosmc.gains_interception[0]  # held until a sample
    new = old.replace(**{'fosmc.gains.interception': [20.0, 40.0], 'fosmc.phi': 0.8})
    got = _sample(node, 2_000_000)
    assert got == pytest.approx(_expected(new, 2e-3), abs=1e-12)
    assert got != pytest.approx(_expected(old, 2e-3), abs=1e-6)
    assert node.cfg == new and node.live.applied == 1 and node.live.pending is None


@pytest.mark.parametrize('name, value, words', [
    ('fosmc.gains.interception', [1.0, -2.0], ["'fosmc.gains.interception'", '[0, 1e+06]']),
    ('fosmc.gains.interception', [1.0], ['2 numbers']),
    ('fosmc.phi', 'wide', ["'fosmc.phi'", 'number', '[1e-06, 1e+06]']),
    ('fosmc.phi', -1.0, ['fosmc.phi', 'out of range']),  # rclpy's range check, from the spec
    ('limits.v_max', -1.0, ["'limits.v_max'", 'or NaN (none)']),
    ('controller.name', 'hptc', ['read-only', 'controller.name']),
    ('strategy.horizon', 1.0, ['read-only', 'strategy.horizon']),  # the error transform's
    ('ros.input_timeout', 1.0, ['read-only']),
])
def test_refused_changes_name_the_key_and_the_range_and_change_nothing(ctx, name, value, words):
    node = _make(ctx, ControllerNode)
    cp = node.cp.copy()
    result, = node.set_parameters([Parameter(name, value=value)])
    assert not result.successful
    assert all(w in result.reason for w in words), result.reason
    assert '\n' not in result.reason
    _sample(node, 1_000_000)
    assert (node.cp == cp).all() and node.live.applied == 0 and node.live.refused == 1


def test_nan_lifts_a_limit_and_a_limit_applies_at_the_next_sample(ctx):
    node = _make(ctx, ControllerNode)
    free = _sample(node, 1_000_000)
    assert abs(free[0]) > 0.5
    assert node.set_parameters([Parameter('limits.v_max', value=0.5)])[0].successful
    assert abs(_sample(node, 2_000_000)[0]) == 0.5
    assert node.diagnostics.total('saturated commands') == 1
    assert node.set_parameters([Parameter('limits.v_max', value=math.nan)])[0].successful
    assert abs(_sample(node, 3_000_000)[0]) > 0.5


def test_error_transform_and_plant_repack_their_own_vectors(ctx):
    et = _make(ctx, ErrorTransformNode)
    assert et.set_parameters([Parameter('strategy.horizon', value=0.9)])[0].successful
    assert et.sp[1] == 0.3 and et.live.apply(0) and et.sp[1] == 0.9
    plant = _make(ctx, PlantNode)
    assert plant.set_parameters([Parameter('dynamics.k_v', value=20.0)])[0].successful
    assert not plant.set_parameters([Parameter('robot.m', value=9.0)])[0].successful
    assert plant.dp[0] == 50.0 and plant.live.apply(0) and plant.dp[0] == 20.0

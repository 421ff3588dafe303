"""/diagnostics, /markers and the /tf import guard, in process (the bag of a real graph is
checked in test_live_graph.py); bringup's status line from the nodes' logs."""
import importlib.util
import math
import sys
import types

import pytest
import rclpy
from rclpy.parameter import Parameter
from visualization_msgs.msg import Marker

from diffbot_interception.launch.status_log import StatusLog
from diffbot_interception.nodes import viz
from diffbot_interception.nodes.controller_node import ControllerNode
from diffbot_interception.nodes.diagnostics import ERROR, OK, WARN
from diffbot_interception.nodes.plant_node import PlantNode
from diffbot_interception.nodes.recorder_node import RecorderNode
from diffbot_interception.testing.bags import lockstep_sample
from diffbot_interception.testing.rosgraph import next_domain
from diffbot_interception.wire.messages import yaw_from_quaternion


@pytest.fixture
def make():
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain())
    nodes = []

    def create(cls, **over):
        over = {'ros.mode': 'lockstep', **over}  # a node's own default is realtime
        node = cls(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in over.items()])
        nodes.append(node)
        return node
    yield create
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown(context=context)


def _feed(node, t_ns, err, twist=(4.0, 1.0)):
    """One lockstep sample through the controller's own subscription callbacks (counted)."""
    e, r = lockstep_sample(t_ns, err, twist)
    node.diagnostics.counted('reference', node.law._on_reference)(r)
    node.diagnostics.counted('tracking_error', node.law._on_error)(e)


def _status(node):
    st = node.diagnostics.status()
    return st.level[0], st.message, {kv.key: kv.value for kv in st.values}


def test_controller_status_levels_follow_its_own_events(make):
    node = make(ControllerNode)
    sent = []
    node.publish = lambda *a: sent.append(a)
    level, message, values = _status(node)
    assert level == WARN and 'no /tracking_error' in message and 'no /reference' in message
    node.diagnostics.tick()
    _feed(node, 1_000_000, (0.3, -0.2, 0.1))
    _feed(node, 2_000_000, (math.nan, 0.0, 0.0))
    level, message, values = _status(node)
    assert (level, message) == (WARN, 'rejected inputs: 1')
    assert values['rejected inputs'] == '1' and values['non-finite commands'] == '0'
    node.diagnostics.tick()
    _feed(node, 3_000_000, (0.3, -0.2, 0.1))
    assert _status(node)[:2] == (OK, 'OK')  # the rejection was in the previous period
    _feed(node, 4_000_000, (1e308, -1e308, 3.0), (1e308, 1e308))  # finite in, inf out
    level, message, values = _status(node)
    assert level == ERROR and message == 'non-finite commands: 1'
    assert sent[-1][1:] == (0.0, 0.0)
    assert float(values['/tracking_error in [Hz]']) > 0.0 and '/cmd_vel out [Hz]' in values


def test_a_standing_graph_without_a_plan_is_idle_not_faulty(make):
    """Standing (bringup gives every node navigation.standing): while the reference node has
    no plan, /reference and /tracking_error are silent and the controller says OK, idle; the
    error transform still warns of a silent /odom (the driver is not idle); a timed graph's
    controller still warns of a silent /reference."""
    from diffbot_interception.nodes.error_transform_node import ErrorTransformNode
    standing = {'ros.mode': 'realtime', 'navigation.standing': True}
    level, message, _ = _status(make(ControllerNode, **standing))
    assert (level, message) == (OK, 'idle (standing: no plan, no /reference)')
    level, message, _ = _status(make(ErrorTransformNode, **standing))
    assert level == WARN and message.startswith('no /odom for') and 'no /reference' not in message
    level, message, _ = _status(make(ControllerNode, **{'ros.mode': 'realtime'}))
    assert level == WARN and 'no /reference' in message


def test_before_a_realtime_start_a_silent_reference_is_the_wait_not_a_fault(make):
    """bringup's start-up delay: until ros.start_time the reference publishes nothing, so the
    controller and the error transform say OK, waiting (bringup printed three WARN lines of
    'no /reference' on every deploy before); the watchdog's zeros of the wait are not counted
    as stale; a silent /odom warns from the second period on (the first is discovery's); once
    t = 0 has passed a silent /reference warns again."""
    import time

    from diffbot_interception.nodes.error_transform_node import ErrorTransformNode
    ahead = {'ros.mode': 'realtime', 'ros.start_time': time.time() + 30.0}
    ctrl = make(ControllerNode, **ahead)
    level, message, _ = _status(ctrl)
    assert level == OK and message.startswith('waiting for the start (t = 0 in '), message
    assert 28.0 < float(message.split(' in ')[1].split()[0]) <= 30.0, message
    ctrl.publish = lambda *a: None
    ctrl._stale_zero()
    assert ctrl.diagnostics.total('stale-input zero commands') == 0
    et = make(ErrorTransformNode, **ahead)
    level, message, _ = _status(et)  # its first period is discovery's too: /odom not yet due
    assert level == OK and message.startswith('waiting for the start'), message
    et.diagnostics.tick()
    level, message, _ = _status(et)  # a driver silent past the first period is a fault
    assert level == WARN and message.startswith('no /odom for') and 'no /reference' not in message
    begun = make(ControllerNode, **{'ros.mode': 'realtime', 'ros.start_time': time.time() + 0.05})
    time.sleep(0.1)
    level, message, _ = _status(begun)
    assert level == WARN and 'no /reference' in message and 'waiting' not in message
    begun.publish = lambda *a: None
    begun._stale_zero()
    assert begun.diagnostics.total('stale-input zero commands') == 1


def test_controller_counts_guard_activations_at_the_singularity(make):
    node = make(ControllerNode, **{'strategy.name': 'reference'})
    node.publish = lambda *a: None
    node.diagnostics.tick()
    _feed(node, 1_000_000, (-1 / 6, 0.1, 0.1))  # lambda2 x_e + lambda3 = 0 (Table 2 lambdas)
    _feed(node, 2_000_000, (0.5, 0.1, 0.1))
    level, message, values = _status(node)
    assert (level, message) == (WARN, 'guard activations: 1') and values['guard activations'] == '1'


def test_plant_warns_while_lockstep_waits_for_its_subscribers(make):
    plant = make(PlantNode)
    level, message, values = _status(plant)
    assert level == WARN and 'waiting' in message and values['t [s]'] == '0'


def test_recorder_status_counts_and_reports_write_errors(make, tmp_path):
    ok = make(RecorderNode, bag_path=str(tmp_path / 'bag'))
    st = ok.diagnostics.status()
    values = {kv.key: kv.value for kv in st.values}
    assert st.level[0] == OK and values['write errors'] == '0' and values['bag'] == str(tmp_path / 'bag')
    bad = make(RecorderNode, bag_path='/proc/no/such/bag')
    st = bad.diagnostics.status()
    assert st.level[0] == ERROR and st.message.startswith('bag not written')
    assert {kv.key: kv.value for kv in st.values}['write errors'] == '1'


# --- /markers, /tf --------------------------------------------------------------------------

def test_marker_array_draws_the_aim_and_the_footprint():
    array = viz.marker_array(1_500_000_000, 'odom', (1.0, 2.0, 0.5), (3.0, 4.0, -1.0), (0.4, 0.3))
    p_vr, arrow, box = array.markers
    assert [m.type for m in array.markers] == [Marker.SPHERE, Marker.ARROW, Marker.CUBE]
    assert len({(m.ns, m.id) for m in array.markers}) == 3  # each replaces its predecessor
    assert (p_vr.pose.position.x, p_vr.pose.position.y) == (3.0, 4.0)
    assert (arrow.pose.position.x, arrow.pose.position.y) == (1.0, 2.0)
    assert yaw_from_quaternion(arrow.pose.orientation) == pytest.approx(-1.0, abs=1e-15)
    assert yaw_from_quaternion(box.pose.orientation) == pytest.approx(0.5, abs=1e-15)
    assert (box.scale.x, box.scale.y) == (0.4, 0.3)
    assert all(m.header.frame_id == 'odom' and m.header.stamp.sec == 1 and
               m.header.stamp.nanosec == 500_000_000 and m.color.a > 0 for m in array.markers)


def test_rate_gate_throttles_by_message_time():
    gate = viz.RateGate(20.0)
    due = [t for t in range(0, 200_000_001, 1_000_000) if gate.due(t)]
    assert due == [0, 50_000_000, 100_000_000, 150_000_000, 200_000_000]
    assert not gate.due(200_000_000)  # a re-sent step
    assert gate.due(10_000_000)  # time went back (a new run): publish again
    assert not any(viz.RateGate(0.0).due(t) for t in (0, 10**9))


def test_tf_import_guard_without_tf2_msgs(make):
    if importlib.util.find_spec('tf2_msgs') is not None:  # a full ROS install has it
        pytest.skip('tf2_msgs is installed here: the guard for its absence cannot be tested')
    assert viz.tf_message_class() is None
    plant = make(PlantNode, **{'ros.mode': 'realtime'})
    assert plant.tf is None
    topics = {t for t, _ in plant.get_publisher_names_and_types_by_node('plant', '/')}
    assert '/odom' in topics and '/tf' not in topics


class _FakeTFMessage:
    """Stands in for tf2_msgs/TFMessage (a list of geometry_msgs/TransformStamped)."""

    def __init__(self, transforms=()):
        self.transforms = list(transforms)


def test_tf_with_tf2_msgs_publishes_odom_to_base_link(make, monkeypatch):
    package = types.ModuleType('tf2_msgs')
    package.msg = types.SimpleNamespace(TFMessage=_FakeTFMessage)
    monkeypatch.setitem(sys.modules, 'tf2_msgs', package)
    monkeypatch.setitem(sys.modules, 'tf2_msgs.msg', package.msg)
    assert viz.tf_message_class() is _FakeTFMessage
    sent = []
    real = PlantNode.publisher

    def publisher(self, msg_type, topic, qos):
        if msg_type is _FakeTFMessage:
            assert topic == '/tf'
            return types.SimpleNamespace(publish=sent.append)
        return real(self, msg_type, topic, qos)
    monkeypatch.setattr(PlantNode, 'publisher', publisher)
    plant = make(PlantNode)
    for k in range(0, 101):
        plant._publish_state(k * 1_000_000)  # lockstep stamps of 1 ms
    assert len(sent) == 3  # 0, 50 and 100 ms at ros.viz_rate = 20 Hz
    tf, = sent[0].transforms
    assert (tf.header.frame_id, tf.child_frame_id) == ('odom', 'base_link')
    assert (tf.transform.translation.x, tf.transform.translation.y) == (6.0, 2.0)
    assert yaw_from_quaternion(tf.transform.rotation) == pytest.approx(math.pi, abs=1e-12)


# --- bringup's status line ------------------------------------------------------------------

def test_status_log_reports_the_worst_status_since_the_last_call(tmp_path):
    logs = {n: tmp_path / f'{n}.log' for n in ('controller', 'plant')}
    log = StatusLog(logs)
    assert log.worst() is None
    logs['controller'].write_text('[INFO] [1.0] [controller]: diagnostics: OK: OK\n')
    logs['plant'].write_text('[WARN] [1.0] [plant]: diagnostics: WARN: lockstep: waiting\n')
    assert log.worst() == ('WARN', 'plant', 'lockstep: waiting')
    with open(logs['plant'], 'a') as fh:
        fh.write('[INFO] [2.0] [plant]: progress: t = 1.0 of 3.0 s\n'
                 '[INFO] [2.1] [plant]: diagnostics: OK: OK\n')
    with open(logs['controller'], 'a') as fh:
        fh.write('[ERROR] [2.0] [controller]: diagnostics: ERROR: non-finite commands: 2\n'
                 '[INFO] [2.5] [controller]: diagnostics: OK: OK\n[INFO] [2.6] [controller]: diagn')
    assert log.summary() == 'diagnostics ERROR (controller: non-finite commands: 2)'  # not lost
    assert log.summary() == 'diagnostics OK'
    with open(logs['controller'], 'a') as fh:
        fh.write('ostics: WARN: guard activations: 3\n')  # the line finished later
    assert log.worst() == ('WARN', 'controller', 'guard activations: 3')

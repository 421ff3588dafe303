"""The live bridge's parts on their own: options, parameter conversions, the graph scan.

The end-to-end checks with an independent client are in test_foxglove_live.py.
"""
import socket
import time
from types import SimpleNamespace

import foxglove
import pytest
import rclpy
from rcl_interfaces.msg import ParameterType, ParameterValue
from rclpy.node import Node
from std_msgs.msg import String

from diffbot_interception.bag.msgdefs import full_definition
from diffbot_interception.foxglove import cli
from diffbot_interception.foxglove.bridge import Bridge, clock_ns
from diffbot_interception.foxglove.params import ParameterError, split_name, to_foxglove, to_ros
from diffbot_interception.launch import bringup
from diffbot_interception.testing.rosgraph import next_domain


def test_bringup_starts_the_bridge_only_when_asked(tmp_path):
    cfg = bringup.load_config(bringup.default_config_path())
    off = bringup.build_parser().parse_args([])
    assert off.foxglove is None and bringup.foxglove_process(cfg, off, tmp_path, tmp_path) == []
    bare = bringup.build_parser().parse_args(['--foxglove'])
    (proc,) = bringup.foxglove_process(cfg, bare, tmp_path, tmp_path)
    assert proc.module == 'diffbot_interception.foxglove' and proc.extra == []
    assert proc.args == ['--port', '8765', '--address', '127.0.0.1', '--sim-time']
    chosen = bringup.build_parser().parse_args(['--foxglove', '9000', '--foxglove-address',
                                                '0.0.0.0'])
    realtime = cfg.replace(**{'ros.mode': 'realtime'})
    (proc,) = bringup.foxglove_process(realtime, chosen, tmp_path, tmp_path)
    assert proc.args == ['--port', '9000', '--address', '0.0.0.0']


def test_bad_ports_and_options_are_refused_with_the_allowed_range(capsys):
    assert bringup.main(['--foxglove', '70000']) == 2
    assert '--foxglove 70000: allowed port 0-65535' in capsys.readouterr().err
    for argv, text in ((['--port', '-1'], '--port -1: allowed 0-65535'),
                       (['--nice', '40'], '--nice 40: allowed 0-19'),
                       (['--scan-period', '0'], '--scan-period 0.0: allowed 0.05-3600 s')):
        with pytest.raises(SystemExit) as exc:
            cli.parse([cli.PROG, *argv])
        assert exc.value.code == 2 and text in capsys.readouterr().err


def test_a_port_in_use_is_a_clear_error_exit_2(capsys):
    with socket.socket() as held:
        held.bind(('127.0.0.1', 0))
        held.listen()
        port = held.getsockname()[1]
        args = cli.parse([cli.PROG, '--port', str(port)])
        with pytest.raises(SystemExit) as exc:
            cli.start_server(args, SimpleNamespace(), SimpleNamespace(), foxglove.Context())
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f'cannot listen on 127.0.0.1:{port}' in err and 'choose another port' in err


def _value(kind, field, value):
    out = ParameterValue(type=kind)
    setattr(out, field, value)
    return out


def test_ros_values_become_typed_foxglove_parameters_and_back():
    double = to_foxglove('/n.a', _value(ParameterType.PARAMETER_DOUBLE, 'double_value', 1.0))
    assert double.get_value() == 1.0 and double.type == foxglove.ParameterType.Float64
    gains = to_foxglove('/n.g', _value(ParameterType.PARAMETER_DOUBLE_ARRAY, 'double_array_value',
                                       [1.0, 2.5]))
    assert gains.get_value() == [1.0, 2.5] and gains.type == foxglove.ParameterType.Float64Array
    assert to_foxglove('/n.s', _value(ParameterType.PARAMETER_STRING, 'string_value',
                                      'fosmc')).get_value() == 'fosmc'
    assert to_foxglove('/n.u', ParameterValue()) is None  # unset
    # JSON has one number type: a 1 for a double parameter is the double 1.0
    assert to_ros('a', 1, ParameterType.PARAMETER_DOUBLE).value.double_value == 1.0
    assert list(to_ros('g', [3, 4], ParameterType.PARAMETER_DOUBLE_ARRAY)
                .value.double_array_value) == [3.0, 4.0]
    with pytest.raises(ParameterError, match="'a': 'x' is not a double"):
        to_ros('a', 'x', ParameterType.PARAMETER_DOUBLE)
    with pytest.raises(ParameterError, match='a value is required'):
        to_ros('a', None, ParameterType.PARAMETER_DOUBLE)
    assert split_name('/error_transform.strategy.horizon') == ('/error_transform',
                                                               'strategy.horizon')
    with pytest.raises(ParameterError, match='expected <node>.<parameter>'):
        split_name('horizon')


def test_clock_is_read_from_its_cdr():
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = 12, 345
    assert clock_ns(serialize_message(msg)) == 12_000_000_345


@pytest.fixture()
def ros():
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain())
    yield context
    rclpy.try_shutdown(context=context)


def _scan_until(bridge, cond, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        bridge.scan()
        if cond():
            return True
        time.sleep(0.1)
    return False


def test_new_topics_are_advertised_vanished_ones_dropped_and_unknown_types_skipped(ros):
    bridge = Bridge(foxglove.Context(), sim_time=False, period=3600.0, context=ros)
    talker = Node('talker', context=ros)
    try:
        pub = talker.create_publisher(String, '/chatter', 1)
        assert _scan_until(bridge, lambda: '/chatter' in bridge.topics)
        channel = bridge.topics['/chatter'].channel
        assert channel.schema_name() == 'std_msgs/msg/String'
        assert channel.schema().encoding == 'ros2msg' and channel.message_encoding == 'cdr'
        assert channel.schema().data == full_definition('std_msgs/msg/String').encode()
        talker.destroy_publisher(pub)
        assert _scan_until(bridge, lambda: '/chatter' not in bridge.topics)
        for _ in range(2):  # a type this machine lacks: skipped, and said once
            bridge._advertise('/tf', ['tf2_msgs/msg/TFMessage'])
        assert '/tf' not in bridge.topics and ('/tf', 'tf2_msgs/msg/TFMessage') in bridge.skipped
    finally:
        talker.destroy_node()
        bridge.destroy_node()

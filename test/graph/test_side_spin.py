"""nodes/side_spin.py: a node on its own executor and thread, as the composed process runs
its recorder in realtime; a callback that raises there is handed to the composed loop,
which ends the run naming the node.  Real rclpy nodes and executors in this process."""
import threading
import time

import pytest
import rclpy
from std_msgs.msg import String

from diffbot_interception.nodes import composed
from diffbot_interception.nodes.process import apply_discovery_defaults, make_executor
from diffbot_interception.nodes.side_spin import SideSpin
from diffbot_interception.testing.domains import claim, release

pytestmark = pytest.mark.timeout(60)


@pytest.fixture
def context():
    apply_discovery_defaults()  # localhost-only discovery
    domain = claim()
    rclpy.init(domain_id=domain[0])  # the default context, as the composed process's
    yield rclpy.get_default_context()
    rclpy.try_shutdown()
    release(domain)


def test_the_side_node_takes_its_messages_on_its_own_thread(context):
    """Messages published on the main executor's node reach the side node's callback, on
    the side thread; stop() ends the thread and the executor can then be spun here."""
    talker = rclpy.create_node('talker', context=context)
    listener = rclpy.create_node('listener', context=context)
    heard = []
    listener.create_subscription(String, 'chat', lambda m: heard.append(
        (m.data, threading.current_thread().name)), 10)
    pub = talker.create_publisher(String, 'chat', 10)
    side = SideSpin(listener, 'listener')
    side.start()
    main = make_executor()
    main.add_node(talker)
    end = time.monotonic() + 10
    while len(heard) < 5 and time.monotonic() < end:
        pub.publish(String(data=f'm{len(heard)}'))
        main.spin_once(timeout_sec=0.05)
    assert len(heard) >= 5 and {name for _, name in heard} == {'spin-listener'}
    assert side.spins(listener) and not side.spins(talker)
    assert side.stop()
    pub.publish(String(data='after'))
    end = time.monotonic() + 5
    while not any(d == 'after' for d, _ in heard) and time.monotonic() < end:
        side.executor.spin_once(timeout_sec=0.05)
    assert ('after', threading.current_thread().name) in heard
    assert side.error is None
    for node in (talker, listener):
        node.destroy_node()


def test_a_callback_raising_on_the_side_thread_ends_the_composed_spin_naming_it(context):
    """The composed loop (composed.spin) returns exit 1 naming the side node when its timer
    raises, as for a node on the main executor."""

    class Failing(rclpy.node.Node):
        latest_stamps = None
        finished = False

        def __init__(self):
            super().__init__('failing', context=context)
            self.create_timer(0.05, self.boom)

        def boom(self):
            raise RuntimeError('side fault')

    class Quiet(rclpy.node.Node):
        latest_stamps = None
        finished = False

    bad, calm = Failing(), Quiet('calm', context=context)
    side = SideSpin(bad, 'failing')
    executor = make_executor()
    executor.add_node(calm)
    side.start()
    nodes = {'failing': bad, 'calm': calm}
    code, why = composed.spin(nodes, executor, {'signal': None, 'nodes': nodes}, side=side)
    assert code == 1 and "node 'failing' failed: RuntimeError: side fault" in why, why
    side.stop()
    for node in (bad, calm):
        node.destroy_node()

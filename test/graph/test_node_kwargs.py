"""Node classes take rclpy's keyword arguments (name, namespace, context, parameter
overrides), as ros2/demos' composable nodes do, so several share one process and executor."""
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from diffbot_interception.nodes.controller_node import ControllerNode
from diffbot_interception.nodes.error_transform_node import ErrorTransformNode
from diffbot_interception.nodes.plant_node import PlantNode
from diffbot_interception.nodes.reference_node import ReferenceNode
from diffbot_interception.testing.rosgraph import next_domain


def test_nodes_share_one_context_and_executor_with_their_own_names_and_parameters():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=next_domain())
    executor = SingleThreadedExecutor(context=ctx)
    over = [Parameter('scenario.duration', value=2.5), Parameter('ros.mode', value='realtime')]
    nodes = [cls(context=ctx, namespace='/robot1', parameter_overrides=over)
             for cls in (ReferenceNode, ErrorTransformNode, ControllerNode, PlantNode)]
    twin = ControllerNode('controller_b', context=ctx, namespace='/robot2',
                          parameter_overrides=[Parameter('controller.name', value='kanayama')])
    try:
        for node in nodes + [twin]:
            executor.add_node(node)
        executor.spin_once(timeout_sec=0.05)
        names = sorted(n.get_fully_qualified_name() for n in nodes + [twin])
        assert names == ['/robot1/controller', '/robot1/error_transform', '/robot1/plant',
                         '/robot1/reference', '/robot2/controller_b']
        assert all(n.cfg.scenario.duration == 2.5 and n.cfg.ros.mode == 'realtime' for n in nodes)
        assert twin.cfg.controller.name == 'kanayama' and twin.cfg.scenario.duration == 10.0
        topics = {t for n in nodes for t, _ in n.get_publisher_names_and_types_by_node(
            n.get_name(), n.get_namespace())}
        assert {'/robot1/cmd_vel', '/robot1/odom', '/robot1/reference'} <= topics
    finally:
        executor.shutdown()
        for node in nodes + [twin]:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)

"""The README's contract: the two commands, CI calling the test one, the parameter table."""
import os
from pathlib import Path

import pytest

from diffbot_interception.core.spec import SPECS
from diffbot_interception.testing.rosgraph import next_domain
from diffbot_interception.tools.readme_table import END, START, param_table

REPO = Path(__file__).resolve().parents[2]
README = (REPO / 'README.md').read_text()


def test_readme_gives_the_two_commands_and_ci_runs_the_test_one():
    assert '\nmake run ' in README and '\nmake test ' in README
    ci = (REPO / '.ci' / 'run').read_text()
    assert 'make test' in ci


def test_readme_parameter_table_matches_the_spec():
    table = README.split(START, 1)[1].split(END, 1)[0].strip()
    assert table == param_table(), 'regenerate: python -m diffbot_interception.tools.readme_table --write'


@pytest.fixture(scope='module')
def declared(tmp_path_factory):
    """{parameter: description} declared by every node, instantiated for real."""
    import functools

    import rclpy
    from rclpy.parameter import Parameter

    from diffbot_interception.nodes.controller_node import ControllerNode
    from diffbot_interception.nodes.error_transform_node import ErrorTransformNode
    from diffbot_interception.nodes.plant_node import PlantNode
    from diffbot_interception.nodes.recorder_node import RecorderNode
    from diffbot_interception.nodes.reference_node import ReferenceNode
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    rclpy.init(domain_id=next_domain())
    out = {}
    bag = str(tmp_path_factory.mktemp('readme') / 'bag')
    recorder = functools.partial(RecorderNode,
                                 parameter_overrides=[Parameter('bag_path', value=bag)])
    try:
        for cls in (ReferenceNode, ErrorTransformNode, ControllerNode, PlantNode, recorder):
            node = cls()
            if hasattr(node, 'close'):
                node.close()
            for name in node._parameters:
                desc = node.describe_parameter(name).description
                out.setdefault(name, desc)
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return out


def test_nodes_declare_every_graph_parameter_with_the_readme_meaning(declared):
    table = README.split(START, 1)[1].split(END, 1)[0]
    offline_only = {s.name for s in SPECS if s.section == 'metrics'}
    spec_names = {s.name for s in SPECS}
    ours = {k for k in declared if k in spec_names}
    assert ours | offline_only == spec_names
    for spec in SPECS:
        if spec.name in declared:
            assert declared[spec.name].startswith(spec.description)
            assert f'| `{spec.name}` |' in table and spec.description in table

"""config/foxglove/diffbot.json: a Foxglove layout that the app imports and that fits our graph.

The structure checked is Foxglove's layout data (``LayoutData`` of foxglove/studio:
``configById`` keyed by ``<panel type>!<id>``, a react-mosaic ``layout`` tree,
``globalVariables``, ``userNodes``) and each panel's config type (``PlotConfig``,
the 3D panel's ``RendererConfig``, ``DiagnosticSummaryConfig``). Every message path is
resolved field by field against the installed message classes
(``get_fields_and_field_types()``), and a real graph shows that every topic the layout
names is published with the type the layout was written for.
"""
import copy
import importlib
import json
import re
import time
from pathlib import Path

import pytest

from diffbot_interception.testing.rosgraph import Listener, next_domain, start_bringup

LAYOUT = Path(__file__).resolve().parents[2] / 'config' / 'foxglove' / 'diffbot.json'

#: The topics the layout is written for, with their types (README: "Viewing in Foxglove").
GRAPH_TOPICS = {
    '/odom': 'nav_msgs/msg/Odometry',
    '/reference': 'nav_msgs/msg/Odometry',
    '/reference_path': 'nav_msgs/msg/Path',
    '/tracking_error': 'geometry_msgs/msg/PoseStamped',
    '/cmd_vel': 'geometry_msgs/msg/TwistStamped',
    '/wheel_states': 'sensor_msgs/msg/JointState',
    '/perturbation': 'geometry_msgs/msg/TwistStamped',
    '/markers': 'visualization_msgs/msg/MarkerArray',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}
#: Published by other parts of issue 15 (markers, diagnostics) that are not merged yet: the
#: graph check lets them be missing and fails once they are published (then empty this set).
PENDING: set = set()  # topics the layout shows that the graph does not publish yet

#: Message types the 3D panel renders (foxglove/studio ThreeDeeRender/ros.ts).
RENDERED_3D = {'nav_msgs/msg/Path', 'visualization_msgs/msg/MarkerArray',
               'visualization_msgs/msg/Marker', 'geometry_msgs/msg/PoseStamped',
               'geometry_msgs/msg/PoseArray', 'geometry_msgs/msg/PoseWithCovarianceStamped'}
CAMERA_KEYS = {'distance', 'perspective', 'phi', 'target', 'targetOffset', 'targetOrientation',
               'thetaOffset', 'fovy', 'near', 'far'}
NUMERIC = {'float', 'double', 'int8', 'uint8', 'int16', 'uint16', 'int32', 'uint32', 'int64',
           'uint64', 'boolean', 'octet', 'char'}
#: FoxQL functions we use: scalar ones keep a number, @rpy turns a quaternion into a struct.
SCALAR_FUNCTIONS = {'abs', 'negative', 'degrees', 'radians', 'sqrt'}
RPY = {'roll': 'double', 'pitch': 'double', 'yaw': 'double'}
_TOKEN = re.compile(r'\.(@?[A-Za-z_]\w*)|\[(\d+|:)\]|\{([A-Za-z_]\w*)==[^}]*\}')
_SEQUENCE = re.compile(r'^sequence<([^,>]+)(?:,\s*\d+)?>$|^(.+)\[\d*\]$')


class LayoutError(AssertionError):
    """The layout does not match Foxglove's format or our graph."""


def message_fields(type_name):
    """``{field: type}`` of an installed message type ``pkg/msg/Name`` or ``pkg/Name``."""
    pkg, *_, name = type_name.split('/')
    cls = getattr(importlib.import_module(f'{pkg}.msg'), name)
    return cls.get_fields_and_field_types()


def resolve_path(path):
    """Type of the value a Foxglove message path points at, checked field by field."""
    topic = re.match(r'^(/[A-Za-z0-9_/]+)', path)
    if not topic or topic.group(1) not in GRAPH_TOPICS:
        raise LayoutError(f'{path}: not a topic of the graph ({", ".join(GRAPH_TOPICS)})')
    cur, rest = GRAPH_TOPICS[topic.group(1)], path[topic.end():]
    while rest:
        tok = _TOKEN.match(rest)
        if not tok:
            raise LayoutError(f'{path}: cannot parse {rest!r}')
        field, index, filt = tok.groups()
        seq = _SEQUENCE.match(cur)
        if index is not None:
            if not seq:
                raise LayoutError(f'{path}: {cur} is not an array')
            cur = seq.group(1) or seq.group(2)
        elif filt is not None:
            if filt not in message_fields(cur):
                raise LayoutError(f'{path}: filter field {filt} not in {cur}')
        elif field.startswith('@'):
            cur = _apply_function(path, field[1:], cur)
        else:
            fields = RPY if cur == '@rpy' else ({} if cur in NUMERIC or seq else message_fields(cur))
            if field not in fields:
                raise LayoutError(f'{path}: {cur} has no field {field!r} (has {sorted(fields)})')
            cur = fields[field]
        rest = rest[tok.end():]
    return cur


def _apply_function(path, name, cur):
    if name == 'rpy' and cur == 'geometry_msgs/Quaternion':
        return '@rpy'
    if name in SCALAR_FUNCTIONS and cur in NUMERIC:
        return 'double'
    raise LayoutError(f'{path}: @{name} does not apply to {cur}')


def mosaic_leaves(node):
    """Panel ids of a react-mosaic tree (a panel id, or a split with first/second)."""
    if isinstance(node, str):
        return [node]
    if not isinstance(node, dict) or node.get('direction') not in ('row', 'column') or \
            not set(node) <= {'direction', 'first', 'second', 'splitPercentage'}:
        raise LayoutError(f'not a mosaic node: {node!r}')
    if not 0 < node.get('splitPercentage', 50) < 100:
        raise LayoutError(f'splitPercentage out of (0, 100): {node!r}')
    return mosaic_leaves(node['first']) + mosaic_leaves(node['second'])


def _check_plot(pid, cfg):
    if cfg.get('xAxisVal') not in ('timestamp', 'index', 'custom', 'currentCustom') or \
            cfg.get('legendDisplay') not in ('floating', 'top', 'left', 'none'):
        raise LayoutError(f'{pid}: xAxisVal or legendDisplay is not one Foxglove knows')
    for key in ('showLegend', 'showPlotValuesInLegend', 'showXAxisLabels', 'showYAxisLabels',
                'isSynced'):
        if not isinstance(cfg.get(key), bool):
            raise LayoutError(f'{pid}: {key} must be a boolean')
    if not cfg.get('paths'):
        raise LayoutError(f'{pid}: no series')
    for series in cfg['paths']:
        if not isinstance(series.get('enabled'), bool) or \
                series.get('timestampMethod') not in ('receiveTime', 'headerStamp'):
            raise LayoutError(f'{pid}: series {series} lacks enabled/timestampMethod')
        if resolve_path(series['value']) not in NUMERIC | {'double'}:
            raise LayoutError(f'{pid}: {series["value"]} is not a number')


def _check_3d(pid, cfg):
    camera = cfg.get('cameraState', {})
    if set(camera) != CAMERA_KEYS or not isinstance(cfg.get('followTf'), str):
        raise LayoutError(f'{pid}: cameraState needs exactly {sorted(CAMERA_KEYS)}, and followTf')
    for topic, settings in cfg.get('topics', {}).items():
        resolve_path(topic)
        if settings.get('visible', True) and GRAPH_TOPICS[topic] not in RENDERED_3D:
            raise LayoutError(f'{pid}: the 3D panel does not draw {GRAPH_TOPICS[topic]}')
    for instance, layer in cfg.get('layers', {}).items():
        if layer.get('instanceId') != instance or not layer.get('layerId'):
            raise LayoutError(f'{pid}: layer {instance} needs instanceId == key and a layerId')


def _check_diagnostics(pid, cfg):
    resolve_path(cfg.get('topicToRender', ''))
    if GRAPH_TOPICS[cfg['topicToRender']] != 'diagnostic_msgs/msg/DiagnosticArray' or \
            cfg.get('minLevel') not in (0, 1, 2, 3) or not isinstance(cfg.get('pinnedIds'), list):
        raise LayoutError(f'{pid}: needs a DiagnosticArray topic, minLevel 0-3, pinnedIds')


CHECKS = {'Plot': _check_plot, '3D': _check_3d, 'DiagnosticSummary': _check_diagnostics}


def check_layout(doc):
    """Raise :class:`LayoutError` unless ``doc`` is a layout Foxglove imports, for our graph."""
    if not isinstance(doc, dict) or not isinstance(doc.get('configById'), dict) or \
            not isinstance(doc.get('globalVariables'), dict) or \
            not isinstance(doc.get('userNodes'), dict) or 'layout' not in doc:
        raise LayoutError('needs configById, layout, globalVariables and userNodes')
    leaves = mosaic_leaves(doc['layout'])
    if sorted(leaves) != sorted(doc['configById']) or len(set(leaves)) != len(leaves):
        raise LayoutError(f'mosaic panels {sorted(leaves)} != configured {sorted(doc["configById"])}')
    for pid, cfg in doc['configById'].items():
        kind = pid.split('!')[0]
        if kind not in CHECKS:
            raise LayoutError(f'{pid}: panel type {kind!r} not one of {sorted(CHECKS)}')
        CHECKS[kind](pid, cfg)


@pytest.fixture(scope='module')
def layout():
    return json.loads(LAYOUT.read_text())


def test_layout_is_valid_for_foxglove_and_our_messages(layout):
    check_layout(layout)
    kinds = [pid.split('!')[0] for pid in layout['configById']]
    assert kinds.count('Plot') == 4 and '3D' in kinds and 'DiagnosticSummary' in kinds
    plotted = {s['value'].split('.')[0] for pid, cfg in layout['configById'].items()
               if pid.startswith('Plot!') for s in cfg['paths']}
    assert {'/tracking_error', '/cmd_vel', '/wheel_states', '/perturbation'} <= plotted
    assert {'/reference_path', '/markers'} <= set(layout['configById']['3D!diffbot']['topics'])


@pytest.mark.parametrize('mutate, reason', [
    (lambda d: d['configById']['Plot!commands']['paths'][0].update(value='/cmd_vel.twist.linear.xx'),
     "has no field 'xx'"),
    (lambda d: d['configById']['Plot!torques']['paths'][0].update(value='/wheel_states.name[0]'),
     'is not a number'),
    (lambda d: d['configById']['Plot!errors']['paths'][2].update(
        value='/tracking_error.pose.position.@rpy.yaw'), '@rpy does not apply'),
    (lambda d: d['configById']['3D!diffbot']['topics'].update({'/tf': {}}), 'not a topic'),
    (lambda d: d['layout'].update(second='Plot!errors'), 'mosaic panels'),
    (lambda d: d['configById']['3D!diffbot']['cameraState'].pop('phi'), 'cameraState'),
    (lambda d: d['configById']['3D!diffbot']['topics'].update({'/cmd_vel': {'visible': True}}),
     'does not draw'),
])
def test_the_check_rejects_broken_layouts(layout, mutate, reason):
    broken = copy.deepcopy(layout)
    mutate(broken)
    with pytest.raises(LayoutError, match=re.escape(reason)):
        check_layout(broken)


def _published(node):
    """``{topic: {types}}`` of the topics that have at least one publisher."""
    return {name: set(types) for name, types in node.get_topic_names_and_types()
            if node.get_publishers_info_by_topic(name)}


def test_the_graph_publishes_every_layout_topic_with_its_type(tmp_path):
    from sensor_msgs.msg import JointState
    domain = next_domain()
    # realtime, long enough to be seen: a lockstep graph without a recorder runs its 4 s in
    # under 3 s, and may be gone before a new listener has discovered it
    with start_bringup(tmp_path / 'run', '--mode', 'realtime', '--duration', '60', '--no-record',
                       '--startup-delay', '1',
                       domain=domain), \
            Listener(domain, 'layout_probe') as lis:
        names = []
        lis.node.create_subscription(JointState, 'wheel_states',
                                     lambda m: names.append(list(m.name)), 10)
        deadline, seen = time.monotonic() + 40, {}
        while time.monotonic() < deadline and (set(GRAPH_TOPICS) - PENDING - set(seen) or not names):
            lis.spin_for(0.2)
            seen = _published(lis.node)
        seen = _published(lis.node)
    for topic, type_name in GRAPH_TOPICS.items():
        if topic in PENDING:
            assert topic not in seen, f'{topic} is published now: remove it from PENDING'
        else:
            assert seen.get(topic) == {type_name}, f'{topic}: published as {seen.get(topic)}'
    assert names and names[0][0].startswith('right') and names[0][1].startswith('left'), \
        f'the layout plots effort[0] as tau_R, effort[1] as tau_L; joint names are {names[:1]}'

"""``--qos-profile-overrides-path``: rosbag2's YAML of QoS profiles per topic.

The format of ``ros2 bag play --qos-profile-overrides-path`` (rosbag2 README,
"Overriding QoS Profiles"; parsed there by ``ros2bag.api.convert_yaml_to_qos_profile``)::

    /odom:
      history: keep_last        # keep_last | keep_all | system_default
      depth: 10
      reliability: best_effort  # reliable | best_effort | system_default | best_available
      durability: transient_local   # volatile | transient_local | system_default | best_available
      deadline: {sec: 0, nsec: 0}   # 0 0: unspecified (infinite)
      lifespan: {sec: 0, nsec: 0}
      liveliness: automatic     # automatic | manual_by_topic | system_default | best_available
      liveliness_lease_duration: {sec: 0, nsec: 0}
      avoid_ros_namespace_conventions: false

As in rosbag2, a topic's override replaces the profile the recorded offers give it
(the keys not written take rclpy's defaults) and ``history`` or ``depth`` is required.
Topics are the recorded names (before ``--remap``).  :func:`parse_overrides` checks the
file without ROS imports; :func:`to_profile` builds the ``rclpy.qos.QoSProfile``.
"""
import yaml

POLICIES = {
    'history': ('system_default', 'keep_last', 'keep_all'),
    'reliability': ('system_default', 'reliable', 'best_effort', 'best_available'),
    'durability': ('system_default', 'transient_local', 'volatile', 'best_available'),
    'liveliness': ('system_default', 'automatic', 'manual_by_topic', 'best_available'),
}
DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
KEYS = tuple(POLICIES) + DURATIONS + ('depth', 'avoid_ros_namespace_conventions')


def _check_profile(where, profile):
    """Return the checked copy of one topic's profile mapping; ValueError naming ``where``."""
    if not isinstance(profile, dict):
        raise ValueError(f'{where}: expected a mapping of QoS policies, not {profile!r}')
    out = {}
    for key, value in profile.items():
        if key in POLICIES:
            if str(value).lower() not in POLICIES[key]:
                raise ValueError(f'{where}.{key}: {value!r} is not one of '
                                 f'{", ".join(POLICIES[key])}')
            out[key] = str(value).lower()
        elif key in DURATIONS:
            if not (isinstance(value, dict) and set(value) == {'sec', 'nsec'} and all(
                    isinstance(v, int) and not isinstance(v, bool) and v >= 0
                    for v in value.values())):
                raise ValueError(f'{where}.{key}: expected {{sec: S, nsec: N}} with integers '
                                 f'>= 0, not {value!r}')
            out[key] = value['sec'] * 1_000_000_000 + value['nsec']
        elif key == 'depth':
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f'{where}.depth: expected an integer >= 0, not {value!r}')
            out[key] = value
        elif key == 'avoid_ros_namespace_conventions':
            if not isinstance(value, bool):
                raise ValueError(f'{where}.{key}: expected true or false, not {value!r}')
            out[key] = value
        else:
            raise ValueError(f'{where}: unknown QoS key {key!r} (allowed: {", ".join(KEYS)})')
    if 'history' not in out and 'depth' not in out:
        raise ValueError(f'{where}: history and/or depth is required (as in rosbag2)')
    return out


def parse_overrides(text, source='--qos-profile-overrides-path'):
    """Return ``{topic: {policy: value}}`` of an overrides YAML text (durations in [ns]).

    Raises
    ------
    ValueError
        Bad YAML, a topic that is not a mapping, an unknown key or value (the message
        names ``source``, the topic and the key, and what is allowed).
    """
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f'{source}: not YAML: {exc}') from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f'{source}: expected a mapping of topic names to QoS profiles')
    out = {}
    for topic, profile in data.items():
        name = str(topic) if str(topic).startswith('/') else '/' + str(topic)
        out[name] = _check_profile(f'{source}: {topic}', profile)
    return out


def load_overrides(path):
    """Return :func:`parse_overrides` of a file; ``ValueError`` (or OSError) naming it."""
    with open(path, encoding='utf-8') as stream:
        return parse_overrides(stream.read(), source=str(path))


def to_profile(override):
    """Return the ``rclpy.qos.QoSProfile`` of one checked override (rclpy defaults elsewhere)."""
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
    enums = {'history': HistoryPolicy, 'reliability': ReliabilityPolicy,
             'durability': DurabilityPolicy, 'liveliness': LivelinessPolicy}
    kwargs = {}
    for key, value in override.items():
        if key in enums:
            kwargs[key] = enums[key].get_from_short_key(value)
        elif key in DURATIONS:
            kwargs[key] = Duration(nanoseconds=value)
        else:
            kwargs[key] = value
    return QoSProfile(**kwargs)

"""QoS profiles as rosbag2 Jazzy records and replays them.

rosbag2 stores the QoS profiles that a topic's publishers offered: as a YAML string
in the MCAP channel metadata (``offered_qos_profiles``) and as a YAML list in
``metadata.yaml`` (version 9). Jazzy writes policy *names* (``keep_last``,
``reliable``, ``transient_local``, ``automatic``, ``unknown`` ...) and durations as
``{sec, nsec}`` (infinite = 9223372036 s 854775807 ns); older bags used the enum
integers, which :func:`qos_from_yaml` reads too. The request/offer adaptation follows
rosbag2's ``Rosbag2QoS::adapt_request_to_offers`` / ``adapt_offer_to_recorded_offers``.
"""
import yaml
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

_INFINITE_NS = 9223372036854775807


class FlatDumper(yaml.SafeDumper):
    """Writes repeated values in full, never as YAML anchors and aliases."""

    def ignore_aliases(self, data):  # noqa: D102
        return True


def _duration(ns):
    return {'sec': int(ns) // 1_000_000_000, 'nsec': int(ns) % 1_000_000_000}


def _policy_name(value):
    name = getattr(value, 'name', value)
    return str(name).lower()


def qos_to_dict(profile):
    """Return one QoS profile as rosbag2 Jazzy stores it (policy names, sec/nsec).

    Parameters
    ----------
    profile : rclpy.qos.QoSProfile or dict
        A profile (e.g. ``TopicEndpointInfo.qos_profile``); a dict passes through.
    """
    if isinstance(profile, dict):
        return profile
    return {
        'history': _policy_name(profile.history),
        'depth': int(profile.depth),
        'reliability': _policy_name(profile.reliability),
        'durability': _policy_name(profile.durability),
        'deadline': _duration(profile.deadline.nanoseconds),
        'lifespan': _duration(profile.lifespan.nanoseconds),
        'liveliness': _policy_name(profile.liveliness),
        'liveliness_lease_duration': _duration(profile.liveliness_lease_duration.nanoseconds),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


def qos_profiles_yaml(profiles):
    """Return the ``offered_qos_profiles`` YAML text of a list of QoS profiles."""
    profiles = [qos_to_dict(p) for p in profiles]
    if not profiles:
        return ''
    return yaml.dump(profiles, Dumper=FlatDumper, sort_keys=False,
                     default_flow_style=False).rstrip('\n')


def default_qos_yaml():
    """Return the offered-QoS YAML of a default publisher (keep_last 10, reliable)."""
    inf = {'sec': _INFINITE_NS // 10**9, 'nsec': _INFINITE_NS % 10**9}
    return qos_profiles_yaml([{
        'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
        'durability': 'volatile', 'deadline': inf, 'lifespan': inf,
        'liveliness': 'automatic', 'liveliness_lease_duration': inf,
        'avoid_ros_namespace_conventions': False}])


def adapt_request_qos(offered, depth=1000):
    """Return a subscription QoS matching every offered profile, as rosbag2 does.

    Parameters
    ----------
    offered : list of rclpy.qos.QoSProfile
        The publishers' profiles (``get_publishers_info_by_topic``).
    depth : int
        Keep-last depth of the subscription [messages].

    Returns
    -------
    rclpy.qos.QoSProfile
        Reliable if all publishers are, else best effort; transient local if all are
        (latched topics), else volatile.
    """
    reliable = bool(offered) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def request_refuses(request, offered):
    """Tell whether a subscription QoS fails to match one of the offered publisher profiles.

    The two incompatibilities :func:`adapt_request_qos` avoids: a reliable request
    and a best-effort offer, a transient-local request and a volatile offer (such a
    publisher's messages never reach the subscription).

    Parameters
    ----------
    request : rclpy.qos.QoSProfile
        The subscription's profile.
    offered : list of rclpy.qos.QoSProfile
        The publishers' profiles.
    """
    return any((request.reliability == ReliabilityPolicy.RELIABLE
                and p.reliability == ReliabilityPolicy.BEST_EFFORT)
               or (request.durability == DurabilityPolicy.TRANSIENT_LOCAL
                   and p.durability == DurabilityPolicy.VOLATILE) for p in offered)


def qos_from_yaml(text, depth=1000):
    """Return a publisher QoS that reproduces recorded offers (rosbag2 play's choice).

    Parameters
    ----------
    text : str
        ``offered_qos_profiles`` YAML (policy names, or the integers of older bags).
    depth : int
        Keep-last depth [messages].

    Returns
    -------
    rclpy.qos.QoSProfile
        Reliability and durability of the offers if they all agree, else reliable and
        volatile.
    """
    try:
        offers = yaml.safe_load(text or '') or []
    except yaml.YAMLError:
        offers = []
    offers = [o for o in offers if isinstance(o, dict)] if isinstance(offers, list) else []
    reliability = {_policy_member(ReliabilityPolicy, o.get('reliability'),
                                  ReliabilityPolicy.RELIABLE) for o in offers}
    durability = {_policy_member(DurabilityPolicy, o.get('durability'),
                                 DurabilityPolicy.VOLATILE) for o in offers}
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=reliability.pop() if len(reliability) == 1 else ReliabilityPolicy.RELIABLE,
        durability=durability.pop() if len(durability) == 1 else DurabilityPolicy.VOLATILE)


def _policy_member(enum, value, default):
    """Return the enum member of a policy given by name (Jazzy) or number (older)."""
    try:
        member = enum(value) if isinstance(value, int) else enum[str(value).upper()]
    except (KeyError, ValueError):
        return default
    if member in (enum.SYSTEM_DEFAULT, enum.UNKNOWN, enum.BEST_AVAILABLE):
        return default
    return member

"""The ROS environment and arguments bringup gives every node it starts.

- Domain and discovery: ``--domain-id`` / ``--discovery-range`` if given, else the
  user's ``ROS_DOMAIN_ID`` / ``ROS_AUTOMATIC_DISCOVERY_RANGE``; with nothing set a
  lockstep simulation takes a private domain (a random one of 1-100) and anything else
  ROS's default domain; discovery is localhost-only unless asked otherwise.
- Namespace and remaps: ``--namespace NS`` and ``--remap FROM:=TO`` become ROS's
  ``-r __ns:=/NS`` and ``-r FROM:=TO`` for every node, and :func:`resolve_topic` says
  which name a node's topic ends up with (for the recorder and the report).

- QoS overrides (rclpy's ``qos_overrides.<topic>.<entity>.<policy>``) from the config:
  :func:`check_qos_override` refuses one our nodes would not take or whose topic is not
  in the graph.

Bad values raise :class:`ArgumentError` with a one-line message naming the option.
"""
from __future__ import annotations

import random
from dataclasses import dataclass

from diffbot_interception.contract import ArgumentError  # noqa: F401  (raised here; re-exported)

#: the values rcl accepts for ROS_AUTOMATIC_DISCOVERY_RANGE (Jazzy)
RANGES = ('LOCALHOST', 'SUBNET', 'OFF', 'SYSTEM_DEFAULT')
#: ROS_DOMAIN_ID values Fast DDS's default port mapping allows
DOMAIN_MAX = 232
PRIVATE_DOMAINS = (1, 100)



@dataclass(frozen=True)
class GraphEnv:
    """Where the graph talks: domain (None: ROS's default, 0) and discovery range."""

    domain: int | None
    domain_source: str
    discovery: str
    discovery_source: str

    def describe(self) -> str:
        domain = ('ROS_DOMAIN_ID unset (ROS default domain 0)' if self.domain is None
                  else f'ROS_DOMAIN_ID={self.domain} ({self.domain_source})')
        return f'{domain}, discovery {self.discovery} ({self.discovery_source})'

    def apply(self, environ) -> dict:
        """A copy of ``environ`` with this domain and range set."""
        env = dict(environ, ROS_AUTOMATIC_DISCOVERY_RANGE=self.discovery)
        env.pop('ROS_DOMAIN_ID', None)
        if self.domain is not None:
            env['ROS_DOMAIN_ID'] = str(self.domain)
        return env


def _domain(value, where: str) -> int:
    try:
        domain = int(str(value).strip())
    except ValueError:
        raise ArgumentError(f'{where} must be an integer in [0, {DOMAIN_MAX}], got {value!r}') from None
    if not 0 <= domain <= DOMAIN_MAX:
        raise ArgumentError(f'{where} must be in [0, {DOMAIN_MAX}], got {domain}')
    return domain


def resolve_environment(environ, domain_id=None, discovery_range=None, private=False,
                        rng=random) -> GraphEnv:
    """The domain and discovery range of a run, from the options and ``environ``.

    ``private``: the run is a lockstep simulation, which may take a private domain when
    neither ``domain_id`` nor ``ROS_DOMAIN_ID`` is set.
    """
    if domain_id is not None:
        domain, dsrc = _domain(domain_id, '--domain-id'), '--domain-id'
    elif environ.get('ROS_DOMAIN_ID', '').strip():
        domain, dsrc = _domain(environ['ROS_DOMAIN_ID'], 'ROS_DOMAIN_ID'), 'from the environment'
    elif private:
        domain, dsrc = rng.randint(*PRIVATE_DOMAINS), 'private to this lockstep simulation'
    else:
        domain, dsrc = None, 'nothing set'
    if discovery_range is not None:
        rng_value, rsrc = discovery_range, '--discovery-range'
    elif environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').strip():
        rng_value, rsrc = environ['ROS_AUTOMATIC_DISCOVERY_RANGE'].strip(), 'from the environment'
    else:
        rng_value, rsrc = 'LOCALHOST', 'default'
    if rng_value not in RANGES:
        where = '--discovery-range' if discovery_range is not None else 'ROS_AUTOMATIC_DISCOVERY_RANGE'
        raise ArgumentError(f'{where} must be one of {", ".join(RANGES)}, got {rng_value!r}')
    return GraphEnv(domain, dsrc, rng_value, rsrc)


def _first_line(exc) -> str:
    line = str(exc).splitlines()[0]
    return line.split(': ', 1)[1] if ': ' in line else line


def normalise_namespace(namespace: str | None) -> str:
    """``robot2`` or ``/robot2`` -> ``/robot2``; None, '' or '/' -> '/' (the root)."""
    from rclpy.validate_namespace import validate_namespace
    if not namespace or namespace == '/':
        return '/'
    ns = namespace if namespace.startswith('/') else '/' + namespace
    try:
        validate_namespace(ns)
    except Exception as exc:  # noqa: BLE001 - rclpy's InvalidNamespaceException
        raise ArgumentError(f'--namespace {namespace!r}: {_first_line(exc)}') from None
    return ns


def parse_remap(item: str) -> tuple[str, str]:
    """``FROM:=TO`` -> (FROM, TO), both valid topic names; special rules are refused."""
    from rclpy.validate_topic_name import validate_topic_name
    src, sep, dst = item.partition(':=')
    if not sep or not src or not dst:
        raise ArgumentError(f'--remap expects FROM:=TO (topic names), got {item!r}')
    if src.startswith('__'):
        raise ArgumentError(f'--remap {item!r}: special rules ({src}) are not passed; '
                            'use --namespace for the namespace')
    for name in (src, dst):
        if ':' in name or '~' in name or '{' in name:
            raise ArgumentError(f'--remap {item!r}: {name!r} must be a plain topic name '
                                '(relative or absolute, no node prefix, ~ or substitution)')
        try:
            validate_topic_name(name)
        except Exception as exc:  # noqa: BLE001 - rclpy's InvalidTopicNameException
            raise ArgumentError(f'--remap {item!r}: {_first_line(exc)}') from None
    return src, dst


def ros_arguments(namespace: str, remaps) -> list[str]:
    """The ``--ros-args`` items of every node: ``-r __ns:=NS`` and one ``-r`` per remap."""
    out = [] if namespace == '/' else ['-r', f'__ns:={namespace}']
    for src, dst in remaps:
        out += ['-r', f'{src}:={dst}']
    return out


def resolve_topic(name: str, namespace: str, remaps) -> str:
    """The fully qualified name a node's topic ``name`` gets, as rcl resolves it.

    The name and each rule's sides are expanded in ``namespace``; the first rule whose
    FROM equals the expanded name gives the result.
    """
    from rclpy.expand_topic_name import expand_topic_name
    full = expand_topic_name(name, 'node', namespace)
    for src, dst in remaps:
        if expand_topic_name(src, 'node', namespace) == full:
            return expand_topic_name(dst, 'node', namespace)
    return full

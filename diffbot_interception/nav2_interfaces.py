"""Nav2's interfaces, where this environment has them: nav2_msgs FollowPath and SpeedLimit.

Two sources, the first that imports wins: a ROS 2 install with Nav2 (its ``nav2_msgs`` on
the Python path, e.g. after sourcing /opt/ros/jazzy), or the wire-compatible package that
``make`` builds into the venv from Nav2 Jazzy's own definitions (interfaces/build_nav2_msgs.py,
interfaces/nav2_msgs/).  A `pip install .` without either has neither: the features that
need them (the ``follow_path`` action server, the ``speed_limit`` input) are off, and
`reason` is the one line that says so and what to do.

A class counts as available only when its type support loads too (the C extension and the
typesupport libraries it links), so an action server created from it will not fail later.
"""
from __future__ import annotations

import functools
import importlib
from dataclasses import dataclass

from rclpy.type_support import check_for_type_support

#: what a user can do when nav2_msgs is missing
REMEDY = ('run `make` in the source tree (it builds nav2_msgs into .venv; needs gcc and g++) '
          'or source a ROS 2 Jazzy install with Nav2 (ros-jazzy-nav2-msgs)')


@dataclass(frozen=True)
class Nav2Interface:
    """One nav2_msgs interface: the class, or None and the reason it is missing."""
    name: str           #: e.g. 'nav2_msgs/action/FollowPath'
    cls: type | None
    origin: str         #: the directory nav2_msgs was imported from ('' when it was not)
    reason: str = ''    #: '' when ``cls`` is usable; else one line: what failed, the remedy

    def __bool__(self) -> bool:
        return self.cls is not None


def _load(kind: str, name: str) -> Nav2Interface:
    full = f'nav2_msgs/{kind}/{name}'
    try:   # optional: a ROS install's nav2_msgs, or the one `make` builds
        import nav2_msgs
        cls = getattr(importlib.import_module(f'nav2_msgs.{kind}'), name)
        check_for_type_support(cls)   # loads the typesupport extension and its libraries
    except ImportError as exc:
        return _missing(full, exc)
    except Exception as exc:   # noqa: BLE001 no such class, a typesupport that does not load
        return _missing(full, exc)
    return Nav2Interface(full, cls, str(next(iter(nav2_msgs.__path__), '')))


def _missing(full: str, exc: Exception) -> Nav2Interface:
    text = str(exc).strip()
    first = f'{type(exc).__name__}: {text.splitlines()[0]}' if text else type(exc).__name__
    return Nav2Interface(full, None, '', f'{full} is not available ({first}): {REMEDY}')


@functools.lru_cache(maxsize=None)
def follow_path() -> Nav2Interface:
    """nav2_msgs/action/FollowPath (what Nav2's bt_navigator sends to ``follow_path``)."""
    return _load('action', 'FollowPath')


@functools.lru_cache(maxsize=None)
def speed_limit() -> Nav2Interface:
    """nav2_msgs/msg/SpeedLimit (what Nav2's speed filter publishes on ``speed_limit``)."""
    return _load('msg', 'SpeedLimit')


def off_line(feature: str, interface: Nav2Interface) -> str:
    """The one log line for a feature that is off, e.g. ``off_line('follow_path action', x)``."""
    return f'{feature} is off: {interface.reason}'

"""What ``mcap_replay`` plays and on which names, as ``ros2 bag play`` (Jazzy) decides it.

No ROS imports: the topic filter (rosbag2's ``allow_topic``: ``--topics``, ``--regex``,
``--exclude-topics``, ``--exclude-regex``), the output names (``--remap``, then
``--namespace``) and :class:`PlayClock`, the bag-time clock that runs at ``rate`` times
wall time and pauses and jumps as rosbag2's ``TimeControllerClock`` does.
"""
import re
import time


def split_ros_args(argv):
    """Split into ``(own arguments, ROS arguments)`` (``--ros-args`` up to ``--``).

    ``rclpy.utilities.remove_ros_args`` is not used: it also takes ``A:=B`` outside
    ``--ros-args`` (the deprecated remap syntax), which is ``--remap``'s own syntax here.
    """
    if '--ros-args' not in argv:
        return list(argv), []
    start = argv.index('--ros-args')
    rest = argv[start:]
    if '--' in rest:
        end = rest.index('--')
        return argv[:start] + rest[end + 1:], rest[:end + 1]
    return argv[:start], rest


def clock_hz(clock, clock_rate, default=100.0):
    """Return the /clock rate [Hz] of ``--clock [HZ]`` and ``--clock-rate``, None without clock.

    ``clock``: False (not given), True (bare ``--clock``) or its HZ.
    """
    if clock is False:
        return None
    if clock is not True and clock_rate is not None:
        raise ValueError('give the /clock rate once: --clock HZ or --clock-rate HZ')
    return clock if clock is not True else (clock_rate or default)


def absolute(topic):
    """Return ``topic`` with a leading ``/`` (rosbag2 expands relative names at the root)."""
    return topic if topic.startswith('/') else '/' + topic


def compile_regex(pattern, option='--regex'):
    """Return the compiled ``pattern`` (None for ''); ``ValueError`` naming ``option``."""
    if not pattern:
        return None
    try:
        return re.compile(pattern)
    except re.error as exc:
        raise ValueError(f'{option}: not a regular expression ({exc}): {pattern!r}') from None


def allow_topic(topic, topics=(), regex=None, exclude_topics=(), exclude_regex=None):
    """Tell whether rosbag2 Jazzy's player plays ``topic``.

    Excluded if in ``exclude_topics`` or if ``exclude_regex`` matches it whole; then, when
    ``topics`` or ``regex`` is given, played only if listed in ``topics`` or matched whole
    by ``regex`` (either suffices).
    """
    if topic in exclude_topics or (exclude_regex is not None and exclude_regex.fullmatch(topic)):
        return False
    if not topics and regex is None:
        return True
    return topic in topics or (regex is not None and bool(regex.fullmatch(topic)))


def select_topics(info, topics, regex, exclude_topics, exclude_regex):
    """Return the items of ``{topic: ...}`` that :func:`allow_topic` lets through.

    ``topics`` and ``exclude_topics`` are lists of names (made absolute), ``regex`` and
    ``exclude_regex`` patterns ('' for none; ``ValueError`` naming the option if bad).
    """
    topics = [absolute(t) for t in topics]
    exclude = [absolute(t) for t in exclude_topics]
    regex = compile_regex(regex, '--regex')
    exclude_regex = compile_regex(exclude_regex, '--exclude-regex')
    return {t: i for t, i in info.items()
            if allow_topic(t, topics, regex, exclude, exclude_regex)}


def parse_remaps(items):
    """Return ``{"/a": "/b"}`` of ``["a:=b", ...]`` (names made absolute); ValueError if malformed."""
    remaps = {}
    for item in items:
        src, sep, dst = item.partition(':=')
        if not sep or not src or not dst:
            raise ValueError(f'--remap expects A:=B, not {item!r}')
        remaps[absolute(src)] = absolute(dst)
    return remaps


def check_namespace(namespace):
    """Return ``namespace`` as ``/a/b`` ('' for none); ``ValueError`` if not a ROS name."""
    if namespace in (None, '', '/'):
        return ''
    ns = absolute(namespace).rstrip('/')
    if not re.fullmatch(r'(/[A-Za-z_][A-Za-z0-9_]*)+', ns):
        raise ValueError(f'--namespace: {namespace!r} is not a ROS namespace '
                         '(tokens of letters, digits and _, not starting with a digit)')
    return ns


def output_name(topic, remaps, namespace):
    """Return the topic a recorded ``topic`` is played on: remapped, then under ``namespace``."""
    return namespace + remaps.get(topic, topic)


class PlayClock:
    """Bag time [ns] that runs at ``rate`` times wall time; pauses, resumes and jumps.

    Parameters
    ----------
    start_ns : int
        Bag time at creation [ns].
    rate : float
        Bag seconds per wall second (> 0).
    paused : bool
        Start paused (bag time frozen at ``start_ns``).
    now : callable
        Wall clock [s] (``time.monotonic``; a fake one in tests).
    """

    def __init__(self, start_ns, rate, paused=False, now=time.monotonic):
        if not rate > 0:
            raise ValueError(f'rate must be > 0, not {rate}')
        self.rate, self._now, self.paused = rate, now, paused
        self._bag_ref, self._wall_ref = int(start_ns), now()

    def bag_now(self):
        """Return the current bag time [ns]."""
        if self.paused:
            return self._bag_ref
        return self._bag_ref + int((self._now() - self._wall_ref) * self.rate * 1e9)

    def pause(self):
        """Freeze bag time where it is (no effect if paused)."""
        if not self.paused:
            self._bag_ref, self.paused = self.bag_now(), True

    def resume(self):
        """Let bag time run on from where it was frozen (no effect if running)."""
        if self.paused:
            self._wall_ref, self.paused = self._now(), False

    def jump(self, bag_ns):
        """Set bag time to ``bag_ns`` [ns], paused or not."""
        self._bag_ref, self._wall_ref = int(bag_ns), self._now()

    def wall_until(self, bag_ns):
        """Return the wall seconds until bag time reaches ``bag_ns`` [s] (None if paused)."""
        if self.paused:
            return None
        return max(0.0, (bag_ns - self.bag_now()) * 1e-9 / self.rate)

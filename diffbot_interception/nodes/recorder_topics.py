"""The recorder's topics: which are recorded, their subscriptions and the QoS they request.

:class:`RecordedTopics` subscribes with ``raw=True`` (CDR bytes, never deserialized) to
the topics the recorder wants, with a QoS that matches the publishers' offers (transient
local for latched topics) and a deep queue; each callback hands the message to the
node's :class:`..bag.recording.Recording` and takes further queued messages directly.

Every ``recorder.discovery_period`` the node calls :meth:`RecordedTopics.discover`,
which looks at each topic's publishers: a topic that appears late is subscribed to; a
publisher whose QoS the subscription cannot match (best effort, volatile) gets a second
subscription that hears every publisher, and the first is removed once messages show that
every publisher it hears sends to the second too (:class:`..bag.handover.Handover`; the
repeats in between are dropped); a publisher of another type on a
recorded topic is reported once and not recorded (a bag holds one type per topic).
"""
import inspect
import time
from collections import Counter

from diffbot_interception.bag import msgdefs
from diffbot_interception.bag.handover import Handover
from diffbot_interception.bag.qos import adapt_request_qos, request_refuses

QUEUE_DEPTH = 1000
#: Further queued messages taken per callback: rclpy's executor costs ~0.1 ms per
#: callback, so draining the queue directly multiplies the drop-free rate.
BATCH = 100
#: A replaced subscription stays this long after its successor was shown to hear every
#: publisher it hears, and repeats are looked for this long after it went [s].
OVERLAP = 1.0
#: ... but no longer than this, shown or not (a publisher that sends nothing) [s].
OVERLAP_LIMIT = 10.0


class _Topic:
    """One recorded topic: its type, subscription(s) and the QoS requested."""

    def __init__(self, type_str, cls, qos, sub):
        self.type, self.cls, self.qos, self.sub = type_str, cls, qos, sub
        self.old = None            # the subscription being replaced
        self.handover = None       # its Handover while it is replaced
        self.heard_at = None       # [s, monotonic] since the successor hears every publisher
        self.since = self.until = 0.0  # [s, monotonic] replaced at / repeats looked for until


class _WithInfo:
    """A ``(data, info)`` subscription callback that also takes the pair as one tuple.

    rclpy's executors call ``callback(data, info)``; the EventsExecutor of the Jazzy
    wheels (rclpy 7.1) calls ``callback((data, info))``.  The signature says two
    arguments, so rclpy asks for the message info either way.
    """

    __signature__ = inspect.Signature([
        inspect.Parameter('data', inspect.Parameter.POSITIONAL_ONLY),
        inspect.Parameter('info', inspect.Parameter.POSITIONAL_ONLY)])

    def __init__(self, call):
        self.call = call

    def __call__(self, *args):
        self.call(*(args if len(args) == 2 else args[0]))


class RecordedTopics:
    """The recorder node's subscriptions into ``recording`` (see the module docstring).

    ``wanted``: the topics to record (empty: every discovered topic not in ``excluded``).
    """

    def __init__(self, node, recording, wanted, excluded):
        self.node, self.recording = node, recording
        self._wanted, self._excluded = wanted, excluded
        self._topics = {}  # name -> _Topic, or None when it cannot be recorded

    def _wants(self, name):
        return name in self._wanted if self._wanted else name not in self._excluded

    def discover(self):
        """Subscribe to new topics, subscribe again where a QoS is not matched, retire."""
        for name, _ in self.node.get_topic_names_and_types():
            if not self._wants(name) or (name in self._topics and self._topics[name] is None):
                continue
            offers = self.node.get_publishers_info_by_topic(name)
            if not offers:
                continue
            if name in self._topics:
                self._update(name, self._topics[name], offers)
            else:
                self._subscribe(name, offers)
        self._retire()

    def _subscribe(self, name, offers):
        counts = Counter(o.topic_type for o in offers)
        type_str = min(counts, key=lambda t: (-counts[t], t))  # most publishers, then by name
        mine = [o for o in offers if o.topic_type == type_str]
        try:
            cls = msgdefs.message_class(type_str)
            self.recording.add_topic(name, type_str, mine)
        except (msgdefs.DefinitionNotFoundError, ValueError) as exc:
            self.node.get_logger().warning(f'not recording {name}: {exc}')
            self._topics[name] = None
            return
        qos = adapt_request_qos([o.qos_profile for o in mine], QUEUE_DEPTH)
        entry = self._topics[name] = _Topic(type_str, cls, qos, self._create(name, cls, qos))
        self.node.get_logger().info(f'recording {name} [{type_str}]')
        self._check_types(name, entry, offers)

    def _create(self, name, cls, qos):
        made = []  # the callback names the subscription that delivered
        callback = _WithInfo(lambda data, info: self._on_message(name, made[0], data, info))
        made.append(self.node.create_subscription(cls, name, callback, qos, raw=True))
        return made[0]

    def _check_types(self, name, entry, offers):
        for type_str in sorted({o.topic_type for o in offers} - {entry.type}):
            if self.recording.note_other_type(name, type_str):
                self.node.get_logger().warning(
                    f'{name}: a publisher of type {type_str} is on this topic, which is recorded '
                    f'as {entry.type}; its messages are not recorded (one type per topic)')

    def _update(self, name, entry, offers):
        """A recorded topic: report other types; subscribe again if a QoS is not matched."""
        self._check_types(name, entry, offers)
        mine = [o.qos_profile for o in offers if o.topic_type == entry.type]
        if entry.old is not None or not request_refuses(entry.qos, mine):
            return
        qos = adapt_request_qos(mine, QUEUE_DEPTH)
        self.recording.start_overlap(name)
        entry.old, entry.sub, entry.qos = entry.sub, self._create(name, entry.cls, qos), qos
        entry.since, entry.handover, entry.heard_at = time.monotonic(), Handover(), None
        self.node.get_logger().info(
            f'{name}: a publisher offers QoS the subscription cannot match; subscribing again '
            f'({qos.reliability.name.lower()}, {qos.durability.name.lower()})')

    def _retire(self):
        """Remove replaced subscriptions once their successors hear every publisher."""
        now = time.monotonic()
        for name, entry in self._topics.items():
            if entry is None:
                continue
            if entry.old is not None and self._handed_over(entry, now):
                self._drain(name, entry.old)
                self.node.destroy_subscription(entry.old)
                self.node.get_logger().info(
                    f'{name}: the replaced subscription removed after {now - entry.since:.1f} s '
                    f'({entry.handover.repeats} repeats dropped)')
                entry.old, entry.handover, entry.until = None, None, now + OVERLAP
            elif entry.until and now >= entry.until:
                self.recording.end_overlap(name)
                entry.until = 0.0

    def _handed_over(self, entry, now):
        """True once every publisher of the old subscription has been heard on the new one
        for OVERLAP (or at OVERLAP_LIMIT, with a warning)."""
        entry.handover.forget(now)
        if entry.handover.heard() < entry.old.get_publisher_count():
            entry.heard_at = None
        elif entry.heard_at is None:
            entry.heard_at = now
        if entry.heard_at is not None and now - entry.heard_at >= OVERLAP:
            return True
        if now - entry.since < OVERLAP_LIMIT:
            return False
        self.node.get_logger().warning(
            f'{entry.old.topic_name}: not every publisher was heard on the new subscription '
            f'within {OVERLAP_LIMIT:g} s; removing the replaced one anyway')
        return True

    def _on_message(self, topic, sub, data, info):
        self._take(topic, sub, data, info)
        entry = self._topics[topic]
        for other in (entry.sub, entry.old):
            if other is not None:
                self._drain(topic, other)

    def _take(self, topic, sub, data, info):
        self.recording.record(topic, data, info)
        entry = self._topics[topic]
        if entry.handover is not None:
            key = (info.get('source_timestamp'), info.get('publication_sequence_number'))
            entry.handover.take(key, sub is entry.old, time.monotonic())

    def _drain(self, topic, sub):
        with sub.handle:
            for _ in range(BATCH):
                taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                self._take(topic, sub, *taken)

"""When a replacing subscription may take over from the one it replaces, from the messages.

The recorder replaces a reliable subscription by a best-effort one when a best-effort
publisher joins a topic (:mod:`..nodes.recorder_topics`). Until a writer has matched the
new reader *on its side* it sends only to the old one, so removing the old subscription
earlier loses that writer's messages. Nothing the recorder can ask shows the writer's
side: the new subscription's matched-publisher count (``get_publisher_count``, the
``matched`` event) is the reader's side, which matches at once a writer the process
already knows, while the writer's process may take a second or more to learn of the new
reader on a loaded machine.

So :class:`Handover` takes the evidence from the messages. The old subscription is
reliable, so each writer's publication sequence numbers reach it in order without gaps
(one *run* per writer). A message delivered by both subscriptions (same source time and
sequence number) shows that its writer sends to the new one; the old subscription may go
once every publisher it has matched has such a run. rclpy's ``MessageInfo`` carries no
publisher GID, so runs stand for writers: a number that continues two runs at once (two
writers at the same count) is no evidence; a writer that publishes nothing is never
heard, and the caller's time limit applies. Messages delivered by only one subscription
are forgotten after ``horizon`` seconds (bounded memory).
"""


class Handover:
    """Evidence that a new subscription hears every writer an old one hears.

    Parameters
    ----------
    horizon : float
        Seconds a message delivered by one subscription waits for its repeat [s].
    """

    def __init__(self, horizon=5.0):
        self.horizon = horizon
        self._runs = []    # [last sequence number on the old subscription, heard on the new]
        self._old = {}     # key -> (run or None, time): delivered by the old one only
        self._new = {}     # key -> time: delivered by the new one only
        self.repeats = 0   # messages delivered by both

    def take(self, key, by_old, now):
        """Note one message, ``key = (source_timestamp, sequence number)``, delivered by
        the old subscription (``by_old``) or the new one, at ``now`` [s]."""
        if by_old:
            run = self._continue(key[1])
            if self._new.pop(key, None) is None:
                self._old[key] = (run, now)
            else:
                self._heard(run)
        else:
            hit = self._old.pop(key, None)
            if hit is None:
                self._new[key] = now
            else:
                self._heard(hit[0])

    def heard(self):
        """Writers (runs) shown to send to the new subscription too."""
        return sum(1 for run in self._runs if run[1])

    def forget(self, now):
        """Drop single deliveries older than ``horizon`` (their repeat is not coming)."""
        self._old = {k: v for k, v in self._old.items() if now - v[1] < self.horizon}
        self._new = {k: t for k, t in self._new.items() if now - t < self.horizon}

    def _heard(self, run):
        self.repeats += 1
        if run is not None:
            run[1] = True

    def _continue(self, seq):
        """The run ``seq`` continues (a new one if none); None when two runs could."""
        if not seq:
            return None
        runs = [run for run in self._runs if run[0] == seq - 1]
        if not runs:
            self._runs.append([seq, False])
            return self._runs[-1]
        runs[0][0] = seq
        return runs[0] if len(runs) == 1 else None

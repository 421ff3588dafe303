"""Missed messages from publication sequence numbers, with several publishers on a topic.

Each DDS writer numbers its samples 1, 2, 3, ...; a jump from ``n`` to ``n + k``
means ``k - 1`` samples of that writer never reached the recorder. rclpy's
``MessageInfo`` gives the sequence number but not the writer (no publisher GID), so
with two publishers on one topic the numbers of both interleave (``100, 1, 101, 2``)
and comparing each with the previous one reports false gaps.

:class:`PublisherSequences` keeps one run of numbers per publisher, as many runs as
the topic has publishers (asked of the ROS graph whenever a number continues no run):
a number continues the run that ends just below it; otherwise it opens a run while
there are fewer runs than publishers; otherwise it is a gap in the run that ends
closest below it; and a number below every run (a publisher replaced by a new one)
restarts the run used longest ago. So no gap is reported while nothing is missed,
each publisher's numbers arrive in order and the graph knows every publisher heard.
A real gap may be booked to another publisher's run when their numbers are close
(a jump from 4 to 6 continues the other run at 5); it is then counted at that run's
next number instead.
"""


class PublisherSequences:
    """Count missed messages on one topic from its publication sequence numbers.

    Parameters
    ----------
    publisher_count : callable
        ``publisher_count()`` returns the topic's current number of publishers
        (e.g. ``Node.count_publishers`` bound to the topic); asked only when a
        number continues no run.

    Attributes
    ----------
    missed : int
        Messages missed so far [messages].
    """

    def __init__(self, publisher_count):
        self._count = publisher_count
        self._runs = []  # [last sequence number, tick of last use]
        self._tick = 0
        self.missed = 0

    def add(self, seq):
        """Take one received sequence number; returns the messages it shows missed.

        Parameters
        ----------
        seq : int or None
            ``publication_sequence_number``; 0 or None (not supported by the
            middleware) is ignored.
        """
        if not seq:
            return 0
        self._tick += 1
        for run in self._runs:
            if run[0] == seq - 1:
                run[:] = [seq, self._tick]
                return 0
        publishers = max(1, int(self._count()))
        while len(self._runs) > publishers:  # publishers left: drop the runs idle longest
            self._runs.remove(min(self._runs, key=lambda r: r[1]))
        if len(self._runs) < publishers:
            self._runs.append([seq, self._tick])
            return 0
        below = [run for run in self._runs if run[0] < seq]
        if not below:  # a new publisher replaced one: restart the run idle longest
            min(self._runs, key=lambda r: r[1])[:] = [seq, self._tick]
            return 0
        run = max(below, key=lambda r: r[0])
        gap = seq - run[0] - 1
        run[:] = [seq, self._tick]
        self.missed += gap
        return gap

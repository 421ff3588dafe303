"""Play messages at their log-time spacing, with rosbag2's pause / resume / play-next.

No ROS imports: :class:`Player` calls ``publish(raw)`` for each message and
``publish_clock(bag_ns)`` on every clock tick; ``mcap_replay`` wires them to rclpy
publishers and its control services to :meth:`Player.pause` and the rest, which are
thread-safe.  As in rosbag2 Jazzy's player, bag time runs from the bag's start (plus
``--start-offset``) at ``rate``; a message is due when bag time reaches its log time;
pausing freezes bag time; ``play_next`` (only while paused) publishes the next message
at once and moves bag time to it, so resuming keeps the recorded spacing from there.
"""
import threading
import time

from diffbot_interception.bag.playback import PlayClock


class Player:
    """Play passes over a bag's messages; control it from other threads.

    Parameters
    ----------
    publish : callable
        ``publish(raw)`` for a due message (``RawMessage``).
    rate : float
        Bag seconds per wall second (> 0).
    start_paused : bool
        Start paused (``--start-paused``).
    publish_clock : callable or None
        ``publish_clock(bag_ns)`` every ``clock_period`` wall seconds during a pass
        (also while paused, with the frozen time); None for no clock.
    clock_period : float
        Wall seconds between clock ticks [s].
    """

    def __init__(self, publish, rate, start_paused=False, publish_clock=None, clock_period=0.01):
        self._publish, self._publish_clock = publish, publish_clock
        self._period = clock_period
        self._cond = threading.Condition()
        self.clock = PlayClock(0, rate, paused=start_paused)
        self._stopped = self._done = False
        self._request = None  # play_next: 'pending', then True / False once answered
        self._next_tick = None

    def play(self, messages, start_ns):
        """Play one pass of ``messages`` (log-time order) from bag time ``start_ns`` [ns].

        Messages logged before ``start_ns`` are skipped.  Returns False if stopped.
        """
        with self._cond:
            self.clock.jump(start_ns)
            self._next_tick = time.monotonic()
        for raw in messages:
            if raw.log_time_ns < start_ns:
                continue
            with self._cond:
                how = self._wait_due(raw.log_time_ns)
                if how == 'stop':
                    return False
                self._publish(raw)
                if how == 'next':
                    self.clock.jump(raw.log_time_ns)
                    self._request = True
                    self._cond.notify_all()
        return not self._stopped

    def _wait_due(self, log_ns):
        """Wait until ``log_ns`` is due or play-next asks; 'due', 'next' or 'stop'."""
        while True:
            if self._stopped:
                return 'stop'
            if self._request == 'pending':
                return 'next'
            if not self.clock.paused and self.clock.bag_now() >= log_ns:
                return 'due'
            timeout = self.clock.wall_until(log_ns)
            if self._publish_clock is not None:
                now = time.monotonic()
                while self._next_tick <= now:
                    self._publish_clock(self.clock.bag_now())
                    self._next_tick += self._period
                tick = self._next_tick - now
                timeout = tick if timeout is None else min(timeout, tick)
            self._cond.wait(timeout)

    def finish(self):
        """No more passes: a waiting play-next gets False."""
        with self._cond:
            self._done = True
            self._cond.notify_all()

    def stop(self):
        """End playing (the current pass returns False)."""
        with self._cond:
            self._stopped = True
            self._cond.notify_all()

    @property
    def stopped(self):
        return self._stopped

    def pause(self):
        """Freeze bag time (no effect if paused)."""
        with self._cond:
            self.clock.pause()
            self._cond.notify_all()

    def resume(self):
        """Let bag time run on (no effect if playing)."""
        with self._cond:
            self.clock.resume()
            self._cond.notify_all()

    def toggle_paused(self):
        """Pause if playing, resume if paused; return whether now paused."""
        with self._cond:
            self.clock.resume() if self.clock.paused else self.clock.pause()
            self._cond.notify_all()
            return self.clock.paused

    def is_paused(self):
        with self._cond:
            return self.clock.paused

    def play_next(self, timeout=None):
        """Publish the next message now (only while paused); return whether one was.

        Waits until the playing thread has published it (or there is none: end of the
        last pass, stopped, resumed meanwhile, or ``timeout`` [s] passed).
        """
        with self._cond:
            if not self.clock.paused or self._request == 'pending':
                return False
            self._request = 'pending'
            self._cond.notify_all()
            answered = self._cond.wait_for(
                lambda: self._request != 'pending' or self._stopped or self._done
                or not self.clock.paused, timeout)
            published = answered and self._request is True
            self._request = None
            return published

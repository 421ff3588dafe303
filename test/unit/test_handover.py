"""Handover: the evidence that a replacing subscription hears every writer (bag/handover.py)."""
from diffbot_interception.bag.handover import Handover


def test_a_writer_heard_only_on_the_old_subscription_is_not_handed_over():
    h = Handover()
    for seq in range(1, 6):
        h.take((seq * 10, seq), True, 0.0)
    assert h.heard() == 0 and h.repeats == 0


def test_a_message_on_both_shows_its_writer_whichever_comes_first():
    h = Handover()
    h.take((10, 1), True, 0.0)
    h.take((20, 2), False, 0.0)   # the new one first
    h.take((20, 2), True, 0.0)
    assert h.heard() == 1 and h.repeats == 1
    h.take((10, 1), False, 0.0)   # the repeat of a message the old one had first
    assert h.heard() == 1 and h.repeats == 2


def test_two_writers_need_a_repeat_each():
    h = Handover()
    for seq in (100, 101, 102):
        h.take((seq, seq), True, 0.0)      # writer A at 100...
    for seq in (1, 2, 3):
        h.take((1000 + seq, seq), True, 0.0)  # writer B at 1...
    h.take((102, 102), False, 0.0)
    assert h.heard() == 1
    h.take((1003, 3), False, 0.0)
    assert h.heard() == 2


def test_two_writers_at_the_same_number_give_no_evidence():
    h = Handover()
    h.take((1, 1), True, 0.0)
    h.take((2, 1), True, 0.0)   # a second writer at 1: a run of its own
    h.take((3, 2), True, 0.0)   # continues both runs: whose?
    h.take((3, 2), False, 0.0)
    assert h.repeats == 1 and h.heard() == 0


def test_single_deliveries_are_forgotten_after_the_horizon():
    h = Handover(horizon=1.0)
    h.take((1, 1), True, 0.0)
    h.forget(2.0)
    h.take((1, 1), False, 2.0)   # too late to count: a message of its own now
    assert h.heard() == 0 and h.repeats == 0

"""The per-stream throttle: rate respected, last sample never lost."""

import pytest
from guia_viewer.throttle import Throttle


def test_unlimited_stream_passes_everything():
    t = Throttle({})
    assert [t.offer("pose", i, now_s=0.0) for i in range(5)] == [0, 1, 2, 3, 4]


def test_rate_limits_to_one_per_period_and_keeps_the_newest():
    t = Throttle({"pose": 10.0})  # 0.1 s
    assert t.offer("pose", "a", now_s=0.00) == "a"
    assert t.offer("pose", "b", now_s=0.03) is None
    assert t.offer("pose", "c", now_s=0.06) is None
    # Not yet due: the period has not elapsed.
    assert t.due(now_s=0.08) == []
    # Due: the newest pending one ("c"), "b" was superseded.
    assert t.due(now_s=0.10) == [("pose", "c")]
    assert t.superseded == 1
    assert t.due(now_s=0.5) == []


def test_sample_after_the_period_goes_at_once():
    t = Throttle({"pose": 10.0})
    assert t.offer("pose", 1, now_s=0.0) == 1
    assert t.offer("pose", 2, now_s=0.15) == 2


def test_many_samples_at_100_hz_give_about_the_rate():
    t = Throttle({"pose": 5.0})
    passed = 0
    for i in range(1000):  # 10 s at 100 Hz
        now = i * 0.01
        if t.offer("pose", i, now_s=now) is not None:
            passed += 1
        passed += len(t.due(now_s=now))
    assert 49 <= passed <= 51


def test_lanes_are_independent():
    t = Throttle({"pose": 1.0, "range": 1.0})
    assert t.offer("pose", "p", now_s=0.0) == "p"
    assert t.offer("range", "r", now_s=0.0) == "r"


def test_negative_rate_is_rejected_with_its_name():
    with pytest.raises(ValueError, match="'range'"):
        Throttle({"range": -1.0})


def test_next_due_is_when_the_earliest_held_sample_may_go():
    t = Throttle({"a": 2.0, "b": 10.0})
    assert t.next_due_s() is None  # nothing held: nothing to wake for
    assert t.offer("a", 1, now_s=0.0) == 1
    assert t.next_due_s() is None
    assert t.offer("a", 2, now_s=0.1) is None
    assert t.next_due_s() == pytest.approx(0.5)
    assert t.offer("b", 1, now_s=0.2) == 1
    assert t.offer("b", 2, now_s=0.25) is None
    assert t.next_due_s() == pytest.approx(0.3)
    assert t.due(t.next_due_s()) == [("b", 2)]  # exactly at its due time
    assert t.next_due_s() == pytest.approx(0.5)
    assert t.due(t.next_due_s()) == [("a", 2)]
    assert t.next_due_s() is None

"""Key repeat: held keys keep moving (resent), released keys stop, stop is immediate."""

import pytest
from guia.base.v1 import base_pb2
from guia_console.teleop import KEYS, STOP, KeyRepeat

FWD = base_pb2.TELEOP_MOVE_FORWARD
LEFT = base_pb2.TELEOP_MOVE_SPIN_LEFT


def run(events, *, until, step=0.05, **kw):
    """Feed key presses at given times, tick every `step`; return (time, move) sent."""
    k = KeyRepeat(**kw)
    sent = []
    presses = sorted(events)
    t = 0.0
    while t <= until + 1e-9:
        while presses and presses[0][0] <= t + 1e-9:
            _, move = presses.pop(0)
            out = k.press(move, t)
            if out is not None:
                sent.append((round(t, 2), out))
        out = k.tick(t)
        if out is not None:
            sent.append((round(t, 2), out))
        t = round(t + step, 10)
    return sent, k


def test_a_single_tap_moves_then_stops_after_release_s():
    sent, k = run([(0.0, FWD)], until=1.0, release_s=0.6, resend_s=0.2)
    assert sent[0] == (0.0, FWD)
    assert sent[-1] == (0.6, STOP)
    # Held (no release yet) for 0.6 s: resent every 0.2 s so the base never times out.
    assert [t for t, m in sent if m == FWD] == [0.0, 0.2, 0.4]
    assert not k.moving


def test_a_held_key_with_terminal_repeat_keeps_moving():
    # Press at 0, repeat delay 0.5 s, then a repeat every 0.03 s until 2.0 s.
    presses = [(0.0, FWD)] + [(0.5 + 0.03 * i, FWD) for i in range(51)]
    sent, _ = run(presses, until=3.0, step=0.01, release_s=0.6, resend_s=0.2)
    moves = [(t, m) for t, m in sent if m == FWD]
    stops = [t for t, m in sent if m == STOP]
    gaps = [b[0] - a[0] for a, b in zip(moves, moves[1:], strict=False)]
    assert max(gaps) <= 0.21  # never silent long enough for a 0.5 s base timeout
    assert len(stops) == 1 and stops[0] == pytest.approx(2.0 + 0.6, abs=0.02)


def test_changing_key_sends_at_once_and_stop_key_is_immediate():
    sent, _ = run([(0.0, FWD), (0.05, LEFT), (0.1, STOP)], until=0.5)
    assert sent[:3] == [(0.0, FWD), (0.05, LEFT), (0.1, STOP)]
    assert all(m == STOP for _, m in sent[2:])
    assert len(sent) == 3  # no second stop


def test_keys_cover_the_nine_moves_and_stop():
    assert set(KEYS.values()) == set(range(1, 10))


def test_bad_periods_are_rejected():
    with pytest.raises(ValueError, match="release_s and resend_s"):
        KeyRepeat(release_s=0.0)

"""Key repeat to teleop moves: holding a key keeps moving, letting go stops.

A terminal gives no key-release events, only a key's presses and its
auto-repeats (after an initial delay of about 0.25-0.6 s, then every
~30 ms). So "released" means "no press of a move key for `release_s`".
While a key is held the current move is resent every `resend_s` (below the
base's `teleop_timeout_s`, after which the base stops on its own); once the
key is released one TELEOP_MOVE_STOP goes out. Pure: the caller gives the
time and sends what `press` and `tick` return.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from guia.base.v1 import base_pb2

STOP = base_pb2.TELEOP_MOVE_STOP

#: Keys of the TUI: a 3x3 block around `s` (stop), plus arrows and space.
KEYS: dict[str, int] = {
    "w": base_pb2.TELEOP_MOVE_FORWARD,
    "up": base_pb2.TELEOP_MOVE_FORWARD,
    "x": base_pb2.TELEOP_MOVE_BACK,
    "down": base_pb2.TELEOP_MOVE_BACK,
    "q": base_pb2.TELEOP_MOVE_FORWARD_LEFT,
    "e": base_pb2.TELEOP_MOVE_FORWARD_RIGHT,
    "z": base_pb2.TELEOP_MOVE_BACK_LEFT,
    "c": base_pb2.TELEOP_MOVE_BACK_RIGHT,
    "a": base_pb2.TELEOP_MOVE_SPIN_LEFT,
    "left": base_pb2.TELEOP_MOVE_SPIN_LEFT,
    "d": base_pb2.TELEOP_MOVE_SPIN_RIGHT,
    "right": base_pb2.TELEOP_MOVE_SPIN_RIGHT,
    "s": STOP,
    "space": STOP,
}


@dataclass
class KeyRepeat:
    """The teleop state of one console."""

    #: No press for this long = the key was released (above the terminal's repeat delay).
    release_s: float = 0.6
    #: Resend the held move this often (below the base's teleop_timeout_s).
    resend_s: float = 0.2
    move: int = field(default=STOP, init=False)
    _last_press_s: float = field(default=float("-inf"), init=False)
    _last_sent_s: float = field(default=float("-inf"), init=False)

    def __post_init__(self) -> None:
        if self.release_s <= 0 or self.resend_s <= 0:
            raise ValueError(
                f"release_s and resend_s must be > 0, got {self.release_s} and {self.resend_s}"
            )

    def press(self, move: int, now_s: float) -> int | None:
        """A key press (or auto-repeat): the move to send now, or None (already sent lately)."""
        self._last_press_s = now_s
        if move == STOP:
            # Stop is sent at once, every time: never rate-limited.
            self.move = STOP
            self._last_sent_s = now_s
            return STOP
        if move != self.move or now_s - self._last_sent_s >= self.resend_s:
            self.move = move
            self._last_sent_s = now_s
            return move
        return None

    def tick(self, now_s: float) -> int | None:
        """Called periodically: resend the held move, or the stop after a release."""
        if self.move == STOP:
            return None
        if now_s - self._last_press_s >= self.release_s:
            self.move = STOP
            self._last_sent_s = now_s
            return STOP
        if now_s - self._last_sent_s >= self.resend_s:
            self._last_sent_s = now_s
            return self.move
        return None

    @property
    def moving(self) -> bool:
        return self.move != STOP

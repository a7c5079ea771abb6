"""Motor watchdog: no fresh motion command within `timeout_s` -> stop.

Armed by a motion command, disarmed by a stop; `check(now)` says when to
send the stop. Pure (time passed in).
"""

from __future__ import annotations


class MotionWatchdog:
    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self._last_s: float | None = None
        self.fired = 0

    def command(self, now_s: float, *, watched: bool = True) -> None:
        """A motion command; `watched` False for one the watchdog does not cover."""
        self._last_s = now_s if watched and self.timeout_s > 0 else None

    def stopped(self) -> None:
        self._last_s = None

    def check(self, now_s: float) -> bool:
        """True once when the last watched command is older than the timeout."""
        if self._last_s is not None and now_s - self._last_s > self.timeout_s:
            self._last_s = None
            self.fired += 1
            return True
        return False

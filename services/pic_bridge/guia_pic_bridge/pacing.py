"""Keeping to the UART's speed on a pty, which has none of its own."""

from __future__ import annotations

import time


class LinePacer:
    """Token bucket at the UART's byte rate (10 bits per byte: start, 8 data, stop)."""

    def __init__(self, baud: int, burst_bytes: int = 256) -> None:
        self.bytes_per_s = baud / 10.0
        self.burst = burst_bytes
        self.tokens = float(burst_bytes)
        self._last = time.monotonic()

    def allow(self, now: float) -> int:
        self.tokens = min(self.burst, self.tokens + (now - self._last) * self.bytes_per_s)
        self._last = now
        return int(self.tokens)

    def spend(self, n: int) -> None:
        self.tokens -= n

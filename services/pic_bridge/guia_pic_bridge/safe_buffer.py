"""The seed's safe buffer: a background reader fills it, consumers take N
bytes or everything up to a terminator (chapter 3 §2.2.2, "Pic_Com").

Thread-safe; bytes received are kept until taken, never dropped. A bound
on the size protects memory if nobody reads: past it the oldest bytes go and
are counted (`overflowed`), which only a stuck consumer can cause.
"""

from __future__ import annotations

import threading
import time


class SafeBuffer:
    def __init__(self, max_bytes: int = 1 << 20) -> None:
        self._data = bytearray()
        self._cond = threading.Condition()
        self._max = max_bytes
        self._closed = False
        self.overflowed = 0

    def __len__(self) -> int:
        with self._cond:
            return len(self._data)

    def put(self, data: bytes) -> None:
        with self._cond:
            self._data += data
            excess = len(self._data) - self._max
            if excess > 0:
                del self._data[:excess]
                self.overflowed += excess
            self._cond.notify_all()

    def close(self) -> None:
        """Wake every waiter; reads then return what is left."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def _wait(self, ready, timeout_s: float | None) -> bool:
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while not ready():
            if self._closed:
                return False
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                return False
            self._cond.wait(left)
        return True

    def read_n(self, n: int, timeout_s: float | None = None) -> bytes | None:
        """Exactly `n` bytes, or None (nothing taken) on timeout or close."""
        with self._cond:
            if not self._wait(lambda: len(self._data) >= n, timeout_s):
                return None
            out = bytes(self._data[:n])
            del self._data[:n]
            return out

    def read_until(self, terminator: bytes, timeout_s: float | None = None) -> bytes | None:
        """Bytes up to and including `terminator`, or None (nothing taken)."""
        with self._cond:
            if not self._wait(lambda: terminator in self._data, timeout_s):
                return None
            end = self._data.index(terminator) + len(terminator)
            out = bytes(self._data[:end])
            del self._data[:end]
            return out

    def read_available(self, timeout_s: float | None = None) -> bytes:
        """Whatever is there (waiting up to `timeout_s` for at least one byte)."""
        with self._cond:
            self._wait(lambda: len(self._data) > 0, timeout_s)
            out = bytes(self._data)
            self._data.clear()
            return out

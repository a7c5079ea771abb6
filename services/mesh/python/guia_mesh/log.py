"""Structured logging: one line per event, `time level service: message key=value ...`."""

from __future__ import annotations

import sys
import threading
import time
from typing import Any

_LEVELS = {"debug": 10, "info": 20, "warning": 30, "error": 40}


class Log:
    """A tiny structured logger to stderr; thread-safe, no global state."""

    def __init__(self, service: str, level: str = "info", stream: Any = None) -> None:
        self.service = service
        self.threshold = _LEVELS.get(level, 20)
        self.stream = stream or sys.stderr
        self._lock = threading.Lock()

    def _emit(self, level: str, message: str, fields: dict[str, Any]) -> None:
        if _LEVELS[level] < self.threshold:
            return
        stamp = (
            time.strftime("%H:%M:%S", time.localtime()) + f".{int(time.time() * 1000) % 1000:03d}"
        )
        extra = " ".join(
            f"{k}={v!r}" if isinstance(v, str) else f"{k}={v}" for k, v in fields.items()
        )
        line = f"{stamp} {level.upper():7} {self.service}: {message}" + (
            f" {extra}" if extra else ""
        )
        with self._lock:
            print(line, file=self.stream, flush=True)

    def debug(self, message: str, **fields: Any) -> None:
        self._emit("debug", message, fields)

    def info(self, message: str, **fields: Any) -> None:
        self._emit("info", message, fields)

    def warning(self, message: str, **fields: Any) -> None:
        self._emit("warning", message, fields)

    def error(self, message: str, **fields: Any) -> None:
        self._emit("error", message, fields)

"""One thread that runs every call into the player, in arrival order.

Zenoh callbacks, clock timers and the audio thread all post here, so the
player itself needs no locks and a slow decode never blocks a callback.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable


class Worker:
    def __init__(self, name: str = "guia-sound-worker") -> None:
        self._queue: queue.Queue[Callable[[], None] | None] = queue.Queue()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def post(self, fn: Callable[[], None]) -> None:
        self._queue.put(fn)

    def _run(self) -> None:
        while (fn := self._queue.get()) is not None:
            try:
                fn()
            except Exception as exc:  # one bad call must not kill the service
                import traceback

                traceback.print_exception(exc)

    def close(self, timeout_s: float = 2.0) -> None:
        self._queue.put(None)
        self._thread.join(timeout_s)

"""The mesh clock: wall time, or the simulator's clock followed from `clock`.

In sim mode the simulator publishes `common.v1.Clock` (sim time, rate, paused);
between messages time is extrapolated at `rate`, so nothing polls: a sleep is
one condition wait whose wall timeout is the remaining sim time over the rate,
woken early by every clock message (pause, step, speed change).
"""

from __future__ import annotations

import heapq
import itertools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass(order=True)
class _Entry:
    due: float
    order: int
    fn: Callable[[], None] = field(compare=False)
    cancelled: bool = field(default=False, compare=False)


class TimerHandle:
    """What `Clock.call_later` returns."""

    def __init__(self, clock: Clock, entry: _Entry) -> None:
        self._clock = clock
        self._entry = entry

    def cancel(self) -> None:
        with self._clock._cond:
            self._entry.cancelled = True
            self._clock._cond.notify_all()

    @property
    def cancelled(self) -> bool:
        return self._entry.cancelled


class Clock:
    """Seconds on the mesh clock. `sim=False`: wall time (epoch seconds)."""

    def __init__(self, *, sim: bool = False) -> None:
        self.sim = sim
        self._cond = threading.Condition()
        self._base_sim = 0.0
        self._base_mono = time.monotonic()
        self._rate = 0.0 if sim else 1.0
        self._started = not sim
        self._seq = 0
        self._heap: list[_Entry] = []
        self._order = itertools.count()
        self._thread: threading.Thread | None = None
        self._closed = False

    # -- reading -----------------------------------------------------------
    def now(self) -> float:
        """Current time in seconds (sim seconds in sim mode, epoch seconds otherwise)."""
        if not self.sim:
            return time.time()
        with self._cond:
            return self._now_locked()

    def _now_locked(self) -> float:
        return self._base_sim + (time.monotonic() - self._base_mono) * self._rate

    def _sched_now(self) -> float:
        return self._now_locked() if self.sim else time.monotonic()

    @property
    def rate(self) -> float:
        return self._rate

    @property
    def started(self) -> bool:
        return self._started

    # -- following the simulator --------------------------------------------
    def update(self, sim_time_s: float, rate: float, paused: bool, seq: int = 0) -> None:
        """Take a clock message (the simulator calls this for its own clock too)."""
        with self._cond:
            self._base_sim = sim_time_s
            self._base_mono = time.monotonic()
            self._rate = 0.0 if paused else max(rate, 0.0)
            self._seq = seq
            self._started = True
            self._cond.notify_all()

    def wait_started(self, timeout_s: float) -> bool:
        """Block (wall time) until the first clock message; True if it came."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not self._started:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    # -- waiting -------------------------------------------------------------
    def _wall_timeout(self, remaining: float) -> float | None:
        if not self.sim:
            return remaining
        return remaining / self._rate if self._rate > 0 else None

    def sleep(self, dt_s: float) -> None:
        """Sleep `dt_s` seconds of mesh time."""
        if dt_s <= 0:
            return
        if not self.sim:
            time.sleep(dt_s)
            return
        with self._cond:
            target = self._now_locked() + dt_s
            while not self._closed:
                remaining = target - self._now_locked()
                if remaining <= 0:
                    return
                self._cond.wait(self._wall_timeout(remaining))

    def wait_for(self, predicate: Callable[[], bool], timeout_s: float | None = None) -> bool:
        """Wait until `predicate()` holds or `timeout_s` mesh seconds pass.

        Whoever changes what the predicate reads calls `notify()`.
        """
        with self._cond:
            target = None if timeout_s is None else self._sched_now() + timeout_s
            while not predicate():
                if self._closed:
                    return False
                if target is None:
                    self._cond.wait()
                    continue
                remaining = target - self._sched_now()
                if remaining <= 0:
                    return predicate()
                self._cond.wait(self._wall_timeout(remaining))
            return True

    def notify(self) -> None:
        """Wake `wait_for` callers so they re-check their predicate."""
        with self._cond:
            self._cond.notify_all()

    # -- timers ----------------------------------------------------------------
    def call_later(self, dt_s: float, fn: Callable[[], None]) -> TimerHandle:
        """Call `fn()` (on the clock's thread) after `dt_s` mesh seconds."""
        with self._cond:
            entry = _Entry(self._sched_now() + max(dt_s, 0.0), next(self._order), fn)
            heapq.heappush(self._heap, entry)
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="guia-clock", daemon=True)
                self._thread.start()
            self._cond.notify_all()
            return TimerHandle(self, entry)

    def _run(self) -> None:
        while True:
            with self._cond:
                while True:
                    if self._closed:
                        return
                    while self._heap and self._heap[0].cancelled:
                        heapq.heappop(self._heap)
                    if not self._heap:
                        self._cond.wait()
                        continue
                    remaining = self._heap[0].due - self._sched_now()
                    if remaining <= 0:
                        entry = heapq.heappop(self._heap)
                        break
                    self._cond.wait(self._wall_timeout(remaining))
            try:
                entry.fn()
            except Exception as exc:  # a timer callback's bug must not stop the clock
                import traceback

                traceback.print_exception(exc)

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()

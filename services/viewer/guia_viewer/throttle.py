"""Per-stream rate limiting that never loses the last word.

A stream limited to `rate_hz` passes at most one sample per `1 / rate_hz`
seconds. A sample that arrives too early is not simply dropped: it waits as
the stream's pending sample (a newer one replaces it) and `due()` hands it
over once the period has elapsed. So a robot that stops is drawn where it
stopped, even when its last pose arrived inside a throttled period.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class _Lane:
    period_s: float
    last_s: float | None = None
    pending: Any = None
    has_pending: bool = False


@dataclass
class Throttle:
    """Rate limits by stream name; a rate of 0 (or a stream not configured) means no limit."""

    rates_hz: dict[str, float] = field(default_factory=dict)
    _lanes: dict[str, _Lane] = field(default_factory=dict, init=False)
    passed: int = field(default=0, init=False)
    superseded: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        for name, rate in self.rates_hz.items():
            if rate < 0:
                raise ValueError(f"rate of stream {name!r} must be >= 0 Hz, got {rate}")
            if rate > 0:
                self._lanes[name] = _Lane(period_s=1.0 / rate)

    def offer(self, name: str, item: Any, now_s: float) -> Any | None:
        """The item if it may go now, else None (it is kept as the stream's pending item)."""
        lane = self._lanes.get(name)
        if lane is None:
            self.passed += 1
            return item
        if lane.last_s is None or now_s >= lane.last_s + lane.period_s:
            lane.last_s = now_s
            if lane.has_pending:
                self.superseded += 1
            lane.pending, lane.has_pending = None, False
            self.passed += 1
            return item
        if lane.has_pending:
            self.superseded += 1
        lane.pending, lane.has_pending = item, True
        return None

    def due(self, now_s: float) -> list[tuple[str, Any]]:
        """Pending items whose period has elapsed, by stream name; they count as passed."""
        out: list[tuple[str, Any]] = []
        for name, lane in self._lanes.items():
            if (
                lane.has_pending
                and lane.last_s is not None
                and now_s >= lane.last_s + lane.period_s  # the test `next_due_s` answers
            ):
                out.append((name, lane.pending))
                lane.last_s = now_s
                lane.pending, lane.has_pending = None, False
                self.passed += 1
        return out

    def next_due_s(self) -> float | None:
        """When the earliest pending item may go (same clock as `offer`), or None if none waits."""
        times = [
            lane.last_s + lane.period_s
            for lane in self._lanes.values()
            if lane.has_pending and lane.last_s is not None
        ]
        return min(times) if times else None

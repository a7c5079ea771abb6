"""A tour being run: its goals, where the brain is in it, and what happened at each goal."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

# Goal statuses (the scenario report's): reached, skipped (already there when
# its turn came), unreachable (no path, or blocked until the brain gave up).
PENDING = "pending"
ACTIVE = "active"
REACHED = "reached"
SKIPPED = "skipped"
UNREACHABLE = "unreachable"


@dataclass(frozen=True)
class TourGoal:
    id: str
    x_m: float
    y_m: float
    sound_id: str = ""
    kind: str = ""
    action_time_s: float = 0.0
    leave_time_s: float = 0.0


@dataclass
class GoalRecord:
    id: str
    status: str = PENDING
    arrived_s: float | None = None
    action_started_s: float | None = None
    action_s: float | None = None
    left_s: float | None = None


@dataclass
class TourRun:
    """One guide run (a tour, or a single navigate-to goal as a one-goal tour)."""

    tour_id: str
    goals: list[TourGoal]
    use_map: bool = True
    index: int = 0
    records: list[GoalRecord] = field(default_factory=list)
    finished: bool = False
    failed: str = ""
    # The tour file the run was asked with ("" = the map service's own), to fetch it again.
    tour_path: str = ""

    def __post_init__(self) -> None:
        if not self.records:
            self.records = [GoalRecord(g.id) for g in self.goals]

    @property
    def current(self) -> TourGoal | None:
        return self.goals[self.index] if self.index < len(self.goals) else None

    @property
    def record(self) -> GoalRecord:
        return self.records[self.index]

    def skip_reached(self, x_m: float, y_m: float, margin_m: float) -> list[str]:
        """Mark as skipped the goals, from the current one on, that the robot is already at."""
        skipped = []
        while (goal := self.current) is not None and (
            math.hypot(goal.x_m - x_m, goal.y_m - y_m) <= margin_m
        ):
            self.record.status = SKIPPED
            skipped.append(goal.id)
            self.index += 1
        return skipped

    def close_current(self, status: str, now_s: float | None = None) -> None:
        rec = self.record
        rec.status = status
        if now_s is not None:
            rec.left_s = now_s
        self.index += 1

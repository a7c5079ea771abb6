"""What the brain's core needs from the world, as plain types (no transport).

The mesh adapter (`node.py`) implements `Ports` over Zenoh; the unit tests
implement it with a fake clock and recorded calls.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from .tour import GoalRecord, TourGoal

Point = tuple[float, float]


class PortError(RuntimeError):
    """A request the brain made could not be answered (service down, bad reply)."""


@dataclass(frozen=True)
class Tour:
    id: str
    goals: list[TourGoal]


# Plan outcomes (nav.v1.PlanStatus without the prefix, lower case).
PLAN_OK = "ok"
PLAN_NO_PATH = "no_path"
PLAN_START_BLOCKED = "start_blocked"
PLAN_GOAL_BLOCKED = "goal_blocked"
PLAN_INVALID = "invalid_request"
PLAN_MAP_UNAVAILABLE = "map_unavailable"


@dataclass(frozen=True)
class PlanOutcome:
    status: str
    waypoints: list[Point] = field(default_factory=list)
    cost_m: float = 0.0
    reason: str = ""
    # What the path was planned with, passed back to the local planner with it.
    safety_m: float = 0.0
    radius_m: float = 0.0
    frame: str = ""
    planned: bool = False  # the global planner's path (not a plan made up without one)


@dataclass(frozen=True)
class StateReport:
    state: str
    user_mode: bool
    tour_id: str
    goal_id: str
    goal_index: int
    goal_count: int
    detail: str
    records: list[GoalRecord]
    tour_finished: bool
    tour_completed: bool
    localization: str = ""
    # Required services with no liveliness token up ("simulator|pic_bridge": neither).
    missing_services: list[str] = field(default_factory=list)


class Ports(Protocol):
    def now(self) -> float: ...
    def publish_state(self, report: StateReport) -> None: ...
    def ack(self, console_id: str, seq: int, accepted: bool, reason: str, code: int) -> None: ...
    def incident(
        self, kind: str, detail: str, *, severity: str, where: Point | None, code: int
    ) -> None: ...
    def fetch_tour(self, path: str) -> Tour: ...
    def plan(self, start: Point, goal: Point) -> PlanOutcome: ...
    def reduce_safety(self, percent: int) -> bool: ...
    def restore_safety(self) -> None: ...
    def send_goal(
        self, goal_id: int, goal: Point, plan: PlanOutcome | None, margin_m: float
    ) -> None: ...
    def preempt(self, reason: str, detail: str) -> None: ...
    def stop_base(self, reason: str) -> None: ...
    def teleop(self, move: str, speed_fraction: float) -> None: ...
    def set_pose(self, x_m: float, y_m: float, yaw_rad: float) -> None: ...
    def relocalize(self, source: str) -> None: ...
    def play_sound(self, request_id: int, sound_id: str) -> None: ...
    def stop_sound(self, reason: str) -> None: ...
    def set_alarm(self, timer_id: str, period_s: float, count: int) -> None: ...
    def cancel_alarm(self, timer_id: str) -> None: ...

"""A fake world for the brain's core: a fake clock with alarms, recorded outputs."""

from __future__ import annotations

import heapq
import math

import pytest
from guia_brain.config import BrainConfig
from guia_brain.core import Brain
from guia_brain.ports import PLAN_OK, PlanOutcome, PortError, StateReport, Tour


class FakeWorld:
    """Implements `Ports`: every call is recorded in `calls` as (name, args...)."""

    def __init__(self) -> None:
        self.t = 0.0
        self.calls: list[tuple] = []
        self.logs: list[str] = []
        self.states: list[StateReport] = []
        self.tour = Tour("t1", [])
        self.tour_error: str | None = None
        self.plan_status: dict[tuple[float, float], list[str]] = {}
        self.reduce_ok = True
        self._alarms: list[tuple[float, int, str, float, int, int]] = []
        self._alarm_seq = 0
        self.brain: Brain | None = None

    # Ports
    def now(self) -> float:
        return self.t

    def publish_state(self, report: StateReport) -> None:
        self.states.append(report)

    def ack(self, console_id, seq, accepted, reason, code) -> None:
        self.calls.append(("ack", seq, accepted, reason))

    def incident(self, kind, detail, *, severity, where, code) -> None:
        self.calls.append(("incident", kind, detail))

    def log(self, message: str) -> None:
        self.logs.append(message)

    def fetch_tour(self, path: str) -> Tour:
        self.calls.append(("fetch_tour", path))
        if self.tour_error:
            raise PortError(self.tour_error)
        return self.tour

    def plan(self, start, goal) -> PlanOutcome:
        self.calls.append(("plan", start, goal))
        queue = self.plan_status.get(goal)
        status = queue.pop(0) if queue else PLAN_OK
        if status != PLAN_OK:
            return PlanOutcome(status, reason="test")
        return PlanOutcome(PLAN_OK, [start, goal], math.dist(start, goal))

    def reduce_safety(self, percent: int) -> bool:
        self.calls.append(("reduce_safety", percent))
        return self.reduce_ok

    def restore_safety(self) -> None:
        self.calls.append(("restore_safety",))

    def send_goal(self, goal_id, goal, plan, margin_m) -> None:
        self.calls.append(("send_goal", goal_id, goal, plan is not None))

    def preempt(self, reason, detail) -> None:
        self.calls.append(("preempt", reason))

    def stop_base(self, reason) -> None:
        self.calls.append(("stop_base", reason))

    def teleop(self, move, speed_fraction) -> None:
        self.calls.append(("teleop", move))

    def set_pose(self, x_m, y_m, yaw_rad) -> None:
        self.calls.append(("set_pose", x_m, y_m, yaw_rad))

    def relocalize(self, source) -> None:
        self.calls.append(("relocalize", source))

    def play_sound(self, request_id, sound_id) -> None:
        self.calls.append(("play_sound", request_id, sound_id))

    def stop_sound(self, reason) -> None:
        self.calls.append(("stop_sound", reason))

    def set_alarm(self, timer_id, period_s, count) -> None:
        self.calls.append(("set_alarm", timer_id, period_s, count))
        self._alarms = [a for a in self._alarms if a[2] != timer_id]
        heapq.heapify(self._alarms)
        self._alarm_seq += 1
        heapq.heappush(
            self._alarms, (self.t + period_s, self._alarm_seq, timer_id, period_s, count, 0)
        )

    def cancel_alarm(self, timer_id) -> None:
        self._alarms = [a for a in self._alarms if a[2] != timer_id]
        heapq.heapify(self._alarms)

    # test helpers
    def lose_alarms(self) -> None:
        """The timer service died: every alarm it held is gone."""
        self._alarms = []

    def tick(self, dt: float, period: float = 0.5) -> None:
        """Like `advance`, with the adapter's own tick (`on_tick`) every `period`."""
        end = self.t + dt
        while self.t < end - 1e-9:
            self.advance(min(period, end - self.t))
            assert self.brain is not None
            self.brain.on_tick(self.t)

    def advance(self, dt: float) -> None:
        """Move the fake clock on, delivering due alarms in time order."""
        end = self.t + dt
        while self._alarms and self._alarms[0][0] <= end + 1e-9:
            due, _, timer_id, period, count, fired = heapq.heappop(self._alarms)
            self.t = due
            fired += 1
            last = count != 0 and fired >= count
            if not last:
                self._alarm_seq += 1
                heapq.heappush(
                    self._alarms, (due + period, self._alarm_seq, timer_id, period, count, fired)
                )
            assert self.brain is not None
            self.brain.on_alarm(timer_id, last)
        self.t = end

    def named(self, name: str) -> list[tuple]:
        return [c for c in self.calls if c[0] == name]

    def last_goal_id(self) -> int:
        return self.named("send_goal")[-1][1]

    def drive(self, brain: Brain, to: tuple[float, float], speed: float = 0.5, dt: float = 0.1):
        """Move the robot in a straight line at `speed`, publishing poses every `dt`."""
        x, y, yaw = brain.pose or (0.0, 0.0, 0.0)
        while math.dist((x, y), to) > 1e-6:
            d = math.dist((x, y), to)
            s = min(d, speed * dt)
            x += (to[0] - x) * s / d
            y += (to[1] - y) * s / d
            self.advance(dt)
            brain.on_pose(x, y, yaw, self.t)


@pytest.fixture
def world():
    return FakeWorld()


@pytest.fixture
def make_brain(world):
    def make(**overrides) -> Brain:
        cfg = BrainConfig(**overrides)
        brain = Brain(cfg, world)
        world.brain = brain
        return brain

    return make

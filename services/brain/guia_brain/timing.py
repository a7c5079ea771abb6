"""The seed's action timing at a tour goal (chapter 4 §2.3.3.4).

`tiempo_accion` t (here `action_time_s`): t > 0, the goal's action (its
sound) starts t s after arriving; t < 0, it starts |t| s before arriving,
from an estimated arrival time (remaining path / speed), the estimate being
trusted within `arrival_estimate_error_s`. `tiempo_salida` (`leave_time_s`):
after arriving, the robot waits

    wait = sync - elapsed + leave

where sync is the action's duration (reported by the sound service) and
elapsed the time since the action started; never less than 0. Pure: times
are plain floats on whatever clock the caller uses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

Point = tuple[float, float]


def remaining_path_m(position: Point, waypoints: Sequence[Point]) -> float:
    """Length of the rest of a path from `position`: to its projection on the
    closest segment, then along the path to its end."""
    if not waypoints:
        return 0.0
    if len(waypoints) == 1:
        return math.dist(position, waypoints[0])
    seg_lengths = [math.dist(a, b) for a, b in zip(waypoints, waypoints[1:], strict=False)]
    best = math.inf
    remaining = 0.0
    px, py = position
    for i, (a, b) in enumerate(zip(waypoints, waypoints[1:], strict=False)):
        ax, ay = a
        bx, by = b
        dx, dy = bx - ax, by - ay
        length2 = dx * dx + dy * dy
        s = 0.0 if length2 == 0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / length2))
        qx, qy = ax + s * dx, ay + s * dy
        off = math.hypot(px - qx, py - qy)
        rest = (1.0 - s) * seg_lengths[i] + sum(seg_lengths[i + 1 :])
        # Rank segments by how far the robot is from them; the rest is the distance.
        if off < best - 1e-9:
            best = off
            remaining = off + rest
    return remaining


def eta_s(remaining_m: float, speed_m_s: float) -> float:
    """Estimated time to arrival; infinite when the speed is not positive."""
    if remaining_m <= 0:
        return 0.0
    if speed_m_s <= 0:
        return math.inf
    return remaining_m / speed_m_s


@dataclass
class GoalTiming:
    """Timing of one goal's action and departure; feed it events, ask it times."""

    action_time_s: float
    leave_time_s: float
    arrival_estimate_error_s: float = 1.0
    action_started_s: float | None = None
    # The action's duration ("sync"); None until the sound service reported it.
    duration_s: float | None = None
    arrived_s: float | None = None

    @property
    def starts_before_arrival(self) -> bool:
        return self.action_time_s < 0

    def due_before_arrival(self, eta: float) -> bool:
        """True when a negative-time action should start now, given the ETA (s)."""
        if not self.starts_before_arrival or self.action_started_s is not None:
            return False
        return eta <= -self.action_time_s + self.arrival_estimate_error_s

    def action_start_at(self) -> float | None:
        """When the action must start, once arrived (None before arrival or once started)."""
        if self.action_started_s is not None or self.arrived_s is None:
            return None
        return self.arrived_s + max(0.0, self.action_time_s)

    def started(self, now: float) -> None:
        self.action_started_s = now

    def arrived(self, now: float) -> None:
        if self.arrived_s is None:
            self.arrived_s = now

    def leave_at(self) -> float | None:
        """When to leave for the next goal; None while it cannot be known yet
        (not arrived, action not started, or its duration not reported)."""
        if self.arrived_s is None or self.action_started_s is None or self.duration_s is None:
            return None
        elapsed_at_arrival = self.arrived_s - self.action_started_s
        wait = self.duration_s - elapsed_at_arrival + self.leave_time_s
        return self.arrived_s + max(0.0, wait)

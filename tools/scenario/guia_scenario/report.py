"""The scenario report (tools/scenario/README.md): what one run did, in numbers.

Pure: built from what the observer collected (plain values), so it is
unit-tested without a mesh.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any


@dataclass
class GoalResult:
    id: str
    status: str
    arrived_s: float | None = None
    action_started_s: float | None = None
    action_s: float | None = None
    left_s: float | None = None


@dataclass
class Observed:
    completed: bool = False
    goals: list[GoalResult] = field(default_factory=list)
    collisions: int = 0
    min_clearance_m: float = math.inf
    distance_m: float = 0.0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    incidents: list[tuple[float, str, str]] = field(default_factory=list)
    # Per local-planner goal id: the largest counters its statuses reported.
    local_counters: dict[int, tuple[int, int, int]] = field(default_factory=dict)
    # Reductions of the global safety distance seen on map/safety_state.
    map_safety_reductions: int = 0
    charges: int = 0


def _num(v: float | None, digits: int = 3) -> float | None:
    if v is None or not math.isfinite(v):
        return None
    return round(v, digits)


def build_report(o: Observed) -> dict[str, Any]:
    local = sum(c[0] for c in o.local_counters.values())
    global_ = sum(c[1] for c in o.local_counters.values())
    local_safety = sum(c[2] for c in o.local_counters.values())
    return {
        "completed": o.completed,
        "goals": [
            {
                "id": g.id,
                "status": g.status,
                "arrived_s": _num(g.arrived_s),
                "action_started_s": _num(g.action_started_s),
                "action_s": _num(g.action_s),
                "left_s": _num(g.left_s),
            }
            for g in o.goals
        ],
        "collisions": o.collisions,
        "min_clearance_m": _num(o.min_clearance_m),
        "distance_m": _num(o.distance_m),
        "sim_time_s": _num(o.sim_time_s),
        "wall_time_s": _num(o.wall_time_s),
        "incidents": [{"t_s": _num(t), "kind": k, "detail": d} for t, k, d in o.incidents],
        "replans": {"global": global_, "local": local},
        "safety_reductions": local_safety + o.map_safety_reductions,
        "charges": o.charges,
    }


def passed(report: dict[str, Any]) -> bool:
    """Exit status 0: the tour completed with no collision."""
    return bool(report["completed"]) and report["collisions"] == 0


def to_json(report: dict[str, Any]) -> str:
    return json.dumps(report, indent=2, ensure_ascii=False)

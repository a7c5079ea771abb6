"""The scenario report (tools/scenario/README.md): what one run did, in numbers.

Pure: built from what the observer collected (plain values), so it is
unit-tested without a mesh.
"""

from __future__ import annotations

import bisect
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
    # (t, x, y) of the simulator's true pose, and (t, x, y, mode) of the
    # localizer's published pose; (t, mode, reason) of each localizer mode change.
    truths: list[tuple[float, float, float]] = field(default_factory=list)
    estimates: list[tuple[float, float, float, str]] = field(default_factory=list)
    localizer: list[tuple[float, str, str]] = field(default_factory=list)
    # When the robot was carried away, from where to where (a kidnap run).
    kidnap: tuple[float, tuple[float, float], tuple[float, float]] | None = None


# The modes the robot drives on: their poses count in the pose error.
DRIVEN_MODES = ("tracking", "odometry")
# Truth farther than this (sim s) from an estimate's stamp is no truth for it.
_MAX_TRUTH_GAP_S = 0.5


def truth_at(truths: list[tuple[float, float, float]], t: float) -> tuple[float, float] | None:
    """The true position at `t`, interpolated between the poses around it."""
    i = bisect.bisect_left(truths, (t, -math.inf, -math.inf))
    if i < len(truths) and truths[i][0] == t:
        return truths[i][1], truths[i][2]
    if i == 0 or i == len(truths):
        return None
    (ta, xa, ya), (tb, xb, yb) = truths[i - 1], truths[i]
    if tb - ta > _MAX_TRUTH_GAP_S:
        return None
    f = (t - ta) / (tb - ta)
    return xa + (xb - xa) * f, ya + (yb - ya) * f


def pose_errors(
    estimates: list[tuple[float, float, float, str]],
    truths: list[tuple[float, float, float]],
    modes: tuple[str, ...] = DRIVEN_MODES,
) -> list[float]:
    """Published against true position, for every estimate of `modes` with a truth."""
    ordered = sorted(truths)
    out = []
    for t, x, y, mode in estimates:
        if mode in modes and (at := truth_at(ordered, t)) is not None:
            out.append(math.hypot(x - at[0], y - at[1]))
    return out


def percentile(values: list[float], q: float) -> float | None:
    if not values:
        return None
    ordered = sorted(values)
    k = min(len(ordered) - 1, max(0, math.ceil(q * len(ordered)) - 1))
    return ordered[k]


def kidnap_figures(o: Observed) -> dict[str, Any] | None:
    """After the robot was carried away: when the localizer noticed, when it found
    the robot again (tracking, within 0.15 m of the truth), and how far the robot
    drove in between (it must not drive while lost)."""
    if o.kidnap is None:
        return None
    t0, start, end = o.kidnap
    after = [(t, m, r) for t, m, r in o.localizer if t >= t0]
    lost = next((t for t, m, _ in after if m not in DRIVEN_MODES), None)
    truths = sorted(o.truths)
    found = None
    if lost is not None:
        for t, x, y, mode in o.estimates:
            if t > lost and mode in DRIVEN_MODES:
                at = truth_at(truths, t)
                if at is not None and math.hypot(x - at[0], y - at[1]) <= 0.15:
                    found = t
                    break

    # Driven, not carried: from the first true pose at the destination on.
    landed = next((t for t, x, y in truths if t >= t0 and math.dist((x, y), end) < 0.05), t0)

    def travelled(a: float, b: float) -> float:
        path = [p for p in truths if max(a, landed) <= p[0] <= b]
        return sum(math.dist(p[1:], q[1:]) for p, q in zip(path, path[1:], strict=False))

    return {
        "t_s": _num(t0),
        "from": [_num(start[0]), _num(start[1])],
        "to": [_num(end[0]), _num(end[1])],
        "detected_after_s": _num(lost - t0) if lost is not None else None,
        "found_after_s": _num(found - t0) if found is not None else None,
        "moved_before_detected_m": _num(travelled(t0 + 1e-6, lost)) if lost is not None else None,
        "moved_while_lost_m": (
            _num(travelled(lost, found if found is not None else math.inf))
            if lost is not None
            else None
        ),
    }


def _num(v: float | None, digits: int = 3) -> float | None:
    if v is None or not math.isfinite(v):
        return None
    return round(v, digits)


def build_report(o: Observed) -> dict[str, Any]:
    local = sum(c[0] for c in o.local_counters.values())
    global_ = sum(c[1] for c in o.local_counters.values())
    local_safety = sum(c[2] for c in o.local_counters.values())
    kidnap = kidnap_figures(o)
    estimates = o.estimates
    if o.kidnap is not None and kidnap is not None:
        # From the kidnap until found again the pose is wrong by design: that
        # stretch is judged by the kidnap's figures, not the pose error.
        t0 = o.kidnap[0]
        back = t0 + kidnap["found_after_s"] if kidnap["found_after_s"] is not None else math.inf
        estimates = [e for e in estimates if not t0 <= e[0] <= back]
    errors = pose_errors(estimates, o.truths)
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
        "pose_error_p95_m": _num(percentile(errors, 0.95)),
        "pose_error_max_m": _num(max(errors) if errors else None),
        "localizer": [{"t_s": _num(t), "mode": m, "reason": r} for t, m, r in o.localizer],
        "kidnap": kidnap,
    }


def passed(report: dict[str, Any]) -> bool:
    """Exit status 0: the tour completed with no collision."""
    return bool(report["completed"]) and report["collisions"] == 0


def to_json(report: dict[str, Any]) -> str:
    return json.dumps(report, indent=2, ensure_ascii=False)

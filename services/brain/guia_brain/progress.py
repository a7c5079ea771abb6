"""The brain's saved progress: what a restarted brain needs to go on with a tour.

A plain JSON-ready dict (`snapshot`), written by the adapter to the progress file
at each change and read back at start (`parse`, which refuses anything it cannot
use whole: a corrupt file is never half-applied). `stale_reason` and
`tour_changed` say why a saved progress is not resumed; `restored_run` is the
run to go on with. No transport, no files here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .tour import ACTIVE, PENDING, REACHED, GoalRecord, TourGoal, TourRun

FORMAT = 1
# What a run is: a tour from the map service (fetched again on resume), or the
# single goal of a navigate-to command (its goal is in the file).
KIND_TOUR = "tour"
KIND_GOAL = "goal"
# A saved time this far in the future (wall s) is a clock that jumped: not trusted.
FUTURE_SLACK_S = 60.0


class ProgressError(ValueError):
    """The saved progress is not usable; the message names the field."""


@dataclass(frozen=True)
class Progress:
    kind: str
    tour_path: str
    tour_id: str
    use_map: bool
    goals: list[TourGoal]
    goal_index: int
    records: list[GoalRecord]
    # The machine state it was in (guide, navigate_with_map, blocked, charging, ...).
    state: str
    # The last goal id sent to the local planner: a resumed brain counts on from it,
    # so no status of a goal from before matches a goal of now.
    leg_goal_id: int
    # Set by the adapter when it writes the file.
    robot_id: str = ""
    saved_wall_s: float = 0.0


def snapshot(run: TourRun | None, *, state: str, leg_goal_id: int) -> dict[str, Any] | None:
    """The progress to save; None when there is nothing to resume (no run, or it ended)."""
    if run is None or run.finished or run.failed or not run.goals:
        return None
    return {
        "format": FORMAT,
        "kind": KIND_GOAL if run.tour_id == "navigate_to" else KIND_TOUR,
        "tour_path": run.tour_path,
        "tour_id": run.tour_id,
        "use_map": run.use_map,
        "goals": [
            {
                "id": g.id,
                "x_m": g.x_m,
                "y_m": g.y_m,
                "sound_id": g.sound_id,
                "kind": g.kind,
                "action_time_s": g.action_time_s,
                "leave_time_s": g.leave_time_s,
            }
            for g in run.goals
        ],
        "goal_index": run.index,
        "records": [
            {
                "id": r.id,
                "status": r.status,
                "arrived_s": r.arrived_s,
                "action_started_s": r.action_started_s,
                "action_s": r.action_s,
                "left_s": r.left_s,
            }
            for r in run.records
        ],
        "state": state,
        "leg_goal_id": leg_goal_id,
    }


def _field(data: dict[str, Any], name: str, kind: type | tuple[type, ...], where: str = "") -> Any:
    if name not in data:
        raise ProgressError(f"{where}{name}: missing")
    value = data[name]
    # bool is an int in Python: a number field must not take true/false, nor the reverse.
    if isinstance(value, bool) and bool not in (kind if isinstance(kind, tuple) else (kind,)):
        raise ProgressError(f"{where}{name}: expected a number, got {value!r}")
    if not isinstance(value, kind):
        raise ProgressError(f"{where}{name}: unexpected {type(value).__name__} {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ProgressError(f"{where}{name}: not a finite number ({value!r})")
    return value


def _optional_time(data: dict[str, Any], name: str, where: str) -> float | None:
    if data.get(name) is None:
        return None
    return float(_field(data, name, (int, float), where))


def parse(data: Any) -> Progress:
    """The progress of a file's JSON; ProgressError (naming the field) if any of it is wrong."""
    if not isinstance(data, dict):
        raise ProgressError(f"expected a JSON object, got {type(data).__name__}")
    fmt = _field(data, "format", int)
    if fmt != FORMAT:
        raise ProgressError(f"format: {fmt}, this brain reads {FORMAT}")
    kind = _field(data, "kind", str)
    if kind not in (KIND_TOUR, KIND_GOAL):
        raise ProgressError(f"kind: {kind!r}, expected {KIND_TOUR!r} or {KIND_GOAL!r}")
    goals_data = _field(data, "goals", list)
    records_data = _field(data, "records", list)
    if not goals_data:
        raise ProgressError("goals: empty")
    if len(records_data) != len(goals_data):
        raise ProgressError(f"records: {len(records_data)} for {len(goals_data)} goals")
    goals = []
    for i, g in enumerate(goals_data):
        where = f"goals[{i}]."
        if not isinstance(g, dict):
            raise ProgressError(f"goals[{i}]: expected an object")
        goals.append(
            TourGoal(
                _field(g, "id", str, where),
                float(_field(g, "x_m", (int, float), where)),
                float(_field(g, "y_m", (int, float), where)),
                _field(g, "sound_id", str, where),
                _field(g, "kind", str, where),
                float(_field(g, "action_time_s", (int, float), where)),
                float(_field(g, "leave_time_s", (int, float), where)),
            )
        )
    records = []
    for i, r in enumerate(records_data):
        where = f"records[{i}]."
        if not isinstance(r, dict):
            raise ProgressError(f"records[{i}]: expected an object")
        rid = _field(r, "id", str, where)
        if rid != goals[i].id:
            raise ProgressError(f"{where}id: {rid!r}, the goal is {goals[i].id!r}")
        records.append(
            GoalRecord(
                rid,
                _field(r, "status", str, where),
                _optional_time(r, "arrived_s", where),
                _optional_time(r, "action_started_s", where),
                _optional_time(r, "action_s", where),
                _optional_time(r, "left_s", where),
            )
        )
    index = _field(data, "goal_index", int)
    if not 0 <= index <= len(goals):
        raise ProgressError(f"goal_index: {index}, not within 0..{len(goals)}")
    return Progress(
        kind=kind,
        tour_path=_field(data, "tour_path", str),
        tour_id=_field(data, "tour_id", str),
        use_map=_field(data, "use_map", bool),
        goals=goals,
        goal_index=index,
        records=records,
        state=_field(data, "state", str),
        leg_goal_id=_field(data, "leg_goal_id", int),
        robot_id=_field(data, "robot_id", str),
        saved_wall_s=float(_field(data, "saved_wall_s", (int, float))),
    )


def stale_reason(p: Progress, *, wall_now_s: float, max_age_s: float, robot_id: str) -> str | None:
    """Why `p` is not to be resumed on these grounds (age, robot); None if it may be."""
    if p.robot_id != robot_id:
        return f"it is robot '{p.robot_id}'s, this is '{robot_id}'"
    age_s = wall_now_s - p.saved_wall_s
    if age_s > max_age_s:
        return f"stale: saved {age_s:.0f} s ago (progress_max_age_s {max_age_s:.0f})"
    if age_s < -FUTURE_SLACK_S:
        return f"saved {-age_s:.0f} s in the future (the wall clock changed?)"
    if p.goal_index >= len(p.goals):
        return "its tour had no goal left"
    return None


def tour_changed(p: Progress, tour_id: str, goals: list[TourGoal]) -> str | None:
    """Why the tour fetched now is not the one saved (another map or tour); None if it is."""
    if tour_id != p.tour_id:
        return f"the tour is now '{tour_id}', the progress is of '{p.tour_id}'"
    now = [(g.id, round(g.x_m, 3), round(g.y_m, 3)) for g in goals]
    saved = [(g.id, round(g.x_m, 3), round(g.y_m, 3)) for g in p.goals]
    if now != saved:
        return f"tour '{tour_id}' has changed since (its goals or their places)"
    return None


def restored_run(p: Progress, goals: list[TourGoal], now_s: float) -> TourRun:
    """The run to go on with, at the saved goal.

    The goal it was driving to is driven to again. A goal it had arrived at (its
    sound playing, or waiting to leave) counts as reached: the visitors heard it,
    or most of it, and the tour goes on with the next one, as a tour interrupted
    to charge does.
    """
    records = [GoalRecord(**vars(r)) for r in p.records]
    run = TourRun(
        p.tour_id,
        goals,
        use_map=p.use_map,
        index=p.goal_index,
        records=records,
        tour_path=p.tour_path,
    )
    if run.current is not None:
        rec = run.record
        if rec.arrived_s is not None:
            run.close_current(REACHED, now_s)
        elif rec.status == ACTIVE:
            rec.status = PENDING
            rec.action_started_s = rec.action_s = None
    return run

"""Shared by the whole-tour tests (tests/scenarios)."""

from __future__ import annotations

from typing import Any

import pytest

# A published pose this far from the truth is the localizer diverged, not a
# planner's or a base's failure: a known defect (issue 17, open) on the museum
# floor, where the 2 m ring sees nothing across whole rooms. 1 in 5 museum
# tours with visitors did it in the last measurements.
DIVERGED_M = 1.0


def expect_failure_if_diverged(report: dict[str, Any], request: pytest.FixtureRequest) -> None:
    """A run whose localizer diverged, or lost the robot and never found it again
    (the robot stops and waits: the other half of issue 17), fails as expected
    (xfail, with the figure); any other failure of the test's assertions stays one."""
    worst = report.get("pose_error_max_m")
    changes = report.get("localizer") or []
    last = changes[-1]["mode"] if changes else "tracking"
    why = None
    if worst is not None and worst > DIVERGED_M:
        why = f"the localizer diverged (pose error max {worst} m)"
    elif last in ("lost", "relocalizing") and not report.get("completed"):
        why = f"the localizer lost the robot at {changes[-1]['t_s']} s and did not find it again"
    if why is not None:
        request.applymarker(pytest.mark.xfail(reason=f"issue 17: {why}", strict=False))


def given_up_without_incident(report: dict[str, Any]) -> list[str]:
    """The goals the tour gave up (status unreachable) that no incident names.

    On a crowded floor a visitor may stand on a goal (mapaEjemplo's door) until
    the robot, having asked to pass and waited, gives it up: the tour goes on,
    with the incident that says so. A goal given up silently is a defect."""
    details = [i["detail"] for i in report.get("incidents", [])]
    return [
        g["id"]
        for g in report["goals"]
        if g["status"] == "unreachable" and not any(g["id"] in d for d in details)
    ]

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

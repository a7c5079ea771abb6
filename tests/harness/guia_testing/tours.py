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
    """A run whose localizer diverged fails as expected (xfail, with the figure); any
    other failure of the test's assertions stays a failure."""
    worst = report.get("pose_error_max_m")
    if worst is not None and worst > DIVERGED_M:
        request.applymarker(
            pytest.mark.xfail(
                reason=f"issue 17: the localizer diverged (pose error max {worst} m)",
                strict=False,
            )
        )

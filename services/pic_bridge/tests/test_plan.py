"""The bridge's copy of the plan: what the PIC gets back after a resync it did not ask for."""

from guia_pic_bridge import protocol as p
from guia_pic_bridge.plan import SetpointPlan, setpoint_frames


def pts(n: int, x0: float = 0.0) -> list[p.Setpoint]:
    return [p.Setpoint(x0 + i, 0.0, 0.5) for i in range(n)]


def test_frames_keep_the_batch_indices_and_only_the_first_replaces():
    frames = setpoint_frames(9, 3, pts(5), True, 2)
    assert [(f.first_index, f.replace, len(f.points)) for f in frames] == [
        (3, True, 2),
        (5, False, 2),
        (7, False, 1),
    ]
    assert all(f.batch_id == 9 for f in frames)


def test_the_rest_of_the_plan_after_progress_across_two_batches():
    plan = SetpointPlan()
    plan.batch(4, pts(3), replace=True)
    plan.batch(5, pts(2, 10.0), replace=False)
    plan.passed(4, 2)  # the PIC is heading for batch 4's setpoint 2
    frames = plan.frames(1)
    assert [(f.batch_id, f.first_index, f.replace, f.points[0].x_m) for f in frames] == [
        (4, 2, True, 2.0),
        (5, 0, False, 10.0),
        (5, 1, False, 11.0),
    ]
    # An older progress (batch 5 not acted on yet) removes nothing of it.
    plan.passed(4, 3)
    assert len(plan) == 2
    plan.passed(5, 2)
    assert len(plan) == 0 and plan.frames(1) == []


def test_a_replacing_batch_or_a_stop_starts_over():
    plan = SetpointPlan()
    plan.batch(1, pts(4), replace=True)
    plan.batch(2, pts(2, 5.0), replace=True)
    assert [(f.batch_id, f.first_index) for f in plan.frames(20)] == [(2, 0)]
    plan.clear()
    assert plan.frames(20) == []

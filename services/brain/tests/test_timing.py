"""The seed's timing rules, pure (GoalTiming) and through the brain on a fake clock."""

import math

import pytest
from guia_brain.core import Command
from guia_brain.ports import Tour
from guia_brain.timing import GoalTiming, eta_s, remaining_path_m
from guia_brain.tour import TourGoal


def goal(gid, x, y, *, sound="", action=0.0, leave=0.0) -> TourGoal:
    return TourGoal(gid, x, y, sound, "vitrina", action, leave)


def test_remaining_path_follows_the_path_from_the_closest_segment():
    path = [(0.0, 0.0), (4.0, 0.0), (4.0, 3.0)]
    assert remaining_path_m((0.0, 0.0), path) == pytest.approx(7.0)
    assert remaining_path_m((2.0, 0.0), path) == pytest.approx(5.0)
    assert remaining_path_m((4.0, 1.0), path) == pytest.approx(2.0)
    # Off the path by 0.5 m: the offset counts.
    assert remaining_path_m((2.0, 0.5), path) == pytest.approx(5.5)
    assert remaining_path_m((1.0, 1.0), [(3.0, 1.0)]) == pytest.approx(2.0)


def test_eta():
    assert eta_s(3.0, 0.5) == pytest.approx(6.0)
    assert eta_s(3.0, 0.0) == math.inf
    assert eta_s(0.0, 0.0) == 0.0


def test_positive_time_starts_after_arrival_and_leaves_after_sync_plus_leave():
    t = GoalTiming(action_time_s=2.0, leave_time_s=3.0)
    assert t.action_start_at() is None  # not arrived
    t.arrived(10.0)
    assert t.action_start_at() == pytest.approx(12.0)
    t.started(12.0)
    assert t.leave_at() is None  # duration not known yet
    t.duration_s = 5.0
    # wait = sync - elapsed + leave with elapsed = -2 at arrival: 10 + 5 + 2 + 3
    assert t.leave_at() == pytest.approx(20.0)


def test_negative_time_starts_before_arrival_from_the_estimate():
    t = GoalTiming(action_time_s=-4.0, leave_time_s=1.0, arrival_estimate_error_s=0.5)
    assert not t.due_before_arrival(eta=6.0)
    assert t.due_before_arrival(eta=4.5)  # within |t| + allowed error
    t.started(100.0)
    assert not t.due_before_arrival(eta=1.0)  # once only
    t.duration_s = 6.0
    t.arrived(104.0)
    assert t.action_start_at() is None
    # wait = 6 - 4 + 1 = 3
    assert t.leave_at() == pytest.approx(107.0)


def test_sound_longer_than_everything_never_leaves_before_it_ends():
    t = GoalTiming(action_time_s=-10.0, leave_time_s=0.0)
    t.started(0.0)
    t.duration_s = 2.0
    t.arrived(10.0)  # the sound ended 8 s ago: wait is clamped to 0
    assert t.leave_at() == pytest.approx(10.0)


def _run_one_goal(world, brain, g, *, duration_s):
    world.tour = Tour("t", [g])
    brain.on_pose(0.0, 0.0, 0.0, world.t)
    brain.on_command(Command("c", 1, "start_guide"))
    assert brain.state == "navigate_with_map"
    goal_id = world.last_goal_id()
    sounds_before = len(world.named("play_sound"))
    world.drive(brain, (g.x_m, g.y_m), speed=0.5)
    brain.on_local_status(goal_id, "arrived", "")
    return goal_id, sounds_before


def test_brain_negative_action_time_and_sync_with_the_sound_duration(world, make_brain):
    brain = make_brain(arrival_estimate_error_s=0.2, sound_timeout_s=100.0)
    g = goal("v1", 5.0, 0.0, sound="vitrina1", action=-4.0, leave=3.0)
    world.tour = Tour("t", [g])
    brain.on_pose(0.0, 0.0, 0.0, 0.0)
    brain.on_command(Command("c", 1, "start_guide"))
    goal_id = world.last_goal_id()
    world.drive(brain, (5.0, 0.0), speed=0.5)  # 10 s leg
    plays = world.named("play_sound")
    assert plays and plays[-1][2] == "vitrina1"
    rec = brain.run.records[0]
    # Started about 4 s (within the allowed 0.2 s error, one pose period) before arrival.
    assert 10.0 - rec.action_started_s == pytest.approx(4.0, abs=0.35)
    brain.on_sound_duration(plays[-1][1], 7.0, "")
    brain.on_local_status(goal_id, "arrived", "")
    arrived = world.t
    assert rec.arrived_s == pytest.approx(arrived)
    elapsed = arrived - rec.action_started_s
    world.advance(7.0 - elapsed + 3.0 - 0.05)
    assert brain.state == "navigate_with_map"  # still waiting
    world.advance(0.1)
    assert brain.state == "idle"  # left; last goal: tour done
    assert rec.status == "reached" and rec.action_s == 7.0
    assert rec.left_s == pytest.approx(arrived + 7.0 - elapsed + 3.0, abs=1e-6)


def test_brain_positive_action_time_waits_after_arrival(world, make_brain):
    brain = make_brain()
    g = goal("v1", 2.0, 0.0, sound="vitrina1", action=2.0, leave=1.0)
    _, sounds_before = _run_one_goal(world, brain, g, duration_s=4.0)
    arrived = world.t
    assert len(world.named("play_sound")) == sounds_before  # not yet
    world.advance(1.9)
    assert len(world.named("play_sound")) == sounds_before
    world.advance(0.2)
    request_id = world.named("play_sound")[-1][1]
    brain.on_sound_duration(request_id, 4.0, "")
    world.advance(4.0 + 1.0 - 0.1 - 0.05)
    assert brain.state == "navigate_with_map"
    world.advance(0.2)
    assert brain.state == "idle"
    rec = brain.run.records[0]
    assert rec.action_started_s == pytest.approx(arrived + 2.0)
    assert rec.left_s == pytest.approx(arrived + 2.0 + 4.0 + 1.0)


def test_missing_sound_duration_times_out_and_the_tour_goes_on(world, make_brain):
    brain = make_brain(sound_timeout_s=2.0)
    g = goal("v1", 1.0, 0.0, sound="nosuch", action=0.0, leave=0.5)
    _run_one_goal(world, brain, g, duration_s=0)
    world.advance(2.0 + 0.5 + 0.01)
    assert brain.state == "idle"
    assert brain.run.records[0].action_s == 0.0


def test_goal_defaults_from_the_seed_parameters(world, make_brain):
    brain = make_brain(action_time_start_s=1.5, action_time_end_s=2.5)
    world.tour = Tour("t", [goal("a", 1.0, 0.0)])
    brain.on_pose(0.0, 0.0, 0.0, 0.0)
    brain.on_command(Command("c", 1, "start_guide"))
    assert brain.timing.action_time_s == 1.5 and brain.timing.leave_time_s == 2.5

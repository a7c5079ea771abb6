"""Restarts on a fake world: the services the brain needs going and coming back,
a restarted local planner or timer, and a restarted brain resuming its tour."""

import copy
import json

from guia_brain.core import Command
from guia_brain.ports import Tour
from guia_brain.tour import TourGoal

NAV = ("map", "global_planner", "local_planner")
ALL = (*NAV, "localizer", "timer", "sound", "simulator")
WALL = 1_700_000_000.0


def g(gid, x, y, sound="", action=0.0, leave=0.0):
    return TourGoal(gid, x, y, sound, "vitrina", action, leave)


GOALS = [g("a", 2.0, 0.0, "s_a", 0.0, 3.0), g("b", 4.0, 0.0), g("c", 4.0, 3.0)]


def up(brain, *names):
    for name in names:
        brain.on_service(name, True)


def started(world, make_brain, **cfg):
    """A brain started with no saved progress, every service up, a tour under way to 'a'."""
    brain = make_brain(**cfg)
    brain.on_start(None, WALL, "guia", "")
    up(brain, *ALL)
    world.tour = Tour("t", list(GOALS))
    brain.on_pose(0.0, 0.0, 0.0, world.t)
    brain.on_command(Command("c", 1, "start_guide"))
    return brain


def saved_of(brain, *, robot_id="guia", wall_s=WALL):
    """What the adapter writes: the core's progress, the robot and the wall time."""
    snap = brain.progress()
    assert snap is not None
    # Through JSON, as the file is.
    return json.loads(json.dumps({**snap, "robot_id": robot_id, "saved_wall_s": wall_s}))


def restart(world, make_brain, saved, *, wall_s=WALL + 5, read_error="", services=ALL):
    """A new brain (the old one died) on the same world, started from `saved`; the
    robot's pose comes (the localizer's next one) where the old brain last had it."""
    pose = world.brain.pose if world.brain is not None else None
    world.calls.clear()
    world.logs.clear()
    brain = make_brain()
    brain.on_start(saved, wall_s, "guia", read_error)
    up(brain, *services)
    if pose is not None:
        brain.on_pose(*pose, world.t)
    return brain


# --- the services --------------------------------------------------------------------


def test_missing_services_are_in_the_state_and_going_and_coming_back_are_incidents(
    world, make_brain
):
    brain = make_brain()
    assert world.states[-1].missing_services == [
        "map", "global_planner", "local_planner", "localizer", "timer", "sound",
        "simulator|pic_bridge",
    ]  # fmt: skip
    up(brain, "map", "global_planner", "local_planner", "localizer", "timer", "sound")
    up(brain, "console", "viewer")  # not needed: no change
    assert world.states[-1].missing_services == ["simulator|pic_bridge"]
    up(brain, "pic_bridge")  # either base will do
    assert world.states[-1].missing_services == []
    assert not world.named("incident")  # first seen: nothing to report
    brain.on_service("sound", False)
    assert world.states[-1].missing_services == ["sound"]
    assert world.named("incident")[-1][:2] == ("incident", "service_gone")
    assert "sound is gone" in world.named("incident")[-1][2]
    brain.on_service("sound", True)
    assert world.states[-1].missing_services == []
    assert world.named("incident")[-1][:2] == ("incident", "service_back")
    brain.on_service("pic_bridge", False)
    assert world.states[-1].missing_services == ["simulator|pic_bridge"]


def test_a_service_that_keeps_going_is_reported_once_then_again_when_it_stays_up(world, make_brain):
    brain = make_brain(service_flap_count=3, service_flap_window_s=60.0)
    up(brain, *ALL)
    for _ in range(6):  # a crash loop: gone and back every 2 s
        brain.on_service("sound", False)
        world.tick(1.0)
        brain.on_service("sound", True)
        world.tick(1.0)
    incidents = [c[1:] for c in world.named("incident")]
    gone = [d for k, d in incidents if k == "service_gone"]
    back = [d for k, d in incidents if k == "service_back"]
    assert len(gone) == 3 and "not reported again" in gone[-1], incidents
    assert len(back) == 2  # the backs before it was flapping
    world.tick(61.0)  # up a whole window: reported again, once
    back = [c[2] for c in world.named("incident") if c[1] == "service_back"]
    assert len(back) == 3 and "stayed up" in back[-1]
    brain.on_service("sound", False)
    assert world.named("incident")[-1][1] == "service_gone"


# --- a restarted local planner -----------------------------------------------------------


def test_a_local_planner_back_during_a_leg_gets_the_goal_again_replanned(world, make_brain):
    brain = started(world, make_brain)
    first = world.named("send_goal")[-1]
    assert first[2] == (2.0, 0.0)
    world.drive(brain, (0.8, 0.0))
    brain.on_service("local_planner", False)
    assert brain.state == "navigate_with_map"
    assert len(world.named("send_goal")) == 1  # nobody to send it to
    brain.on_service("local_planner", True)
    again = world.named("send_goal")[-1]
    assert again[2] == (2.0, 0.0) and again[1] > first[1] and again[3]  # with a path
    assert world.named("plan")[-1][1:] == ((0.8, 0.0), (2.0, 0.0))  # from where it is
    # The old goal id's statuses are ignored; the new one's count.
    brain.on_local_status(first[1], "arrived", "")
    assert brain.run.records[0].arrived_s is None
    world.drive(brain, (2.0, 0.0))
    brain.on_local_status(again[1], "arrived", "")
    assert brain.run.records[0].arrived_s is not None


def test_a_local_planner_back_with_no_leg_under_way_gets_nothing(world, make_brain):
    brain = make_brain()
    up(brain, *ALL)
    brain.on_service("local_planner", False)
    brain.on_service("local_planner", True)
    assert not world.named("send_goal")
    brain = started(world, make_brain)
    world.drive(brain, (2.0, 0.0))
    brain.on_local_status(world.last_goal_id(), "arrived", "")  # at 'a', its sound playing
    n = len(world.named("send_goal"))
    brain.on_service("local_planner", False)
    brain.on_service("local_planner", True)
    assert len(world.named("send_goal")) == n


# --- a restarted timer, or one that lost an alarm ------------------------------------------


def at_goal_a_waiting_to_leave(world, make_brain):
    brain = started(world, make_brain)
    world.drive(brain, (2.0, 0.0))
    brain.on_local_status(world.last_goal_id(), "arrived", "")
    play = world.named("play_sound")[-1]
    brain.on_sound_duration(play[1], 2.0, "")  # sync 2 s + leave 3 s: leaves 5 s after arrival
    return brain


def test_a_leave_alarm_lost_with_the_timer_is_handled_by_the_brain(world, make_brain):
    brain = at_goal_a_waiting_to_leave(world, make_brain)
    world.lose_alarms()  # the timer dies with the leave alarm (and the timer never returns)
    world.tick(5.0)
    assert brain.state == "navigate_with_map" and brain.run.index == 0  # not yet: on time
    world.tick(1.5)  # the grace (1 s) past the due time
    assert brain.run.index == 1 and brain.state == "navigate_with_map"
    assert world.named("send_goal")[-1][2] == (4.0, 0.0)
    assert any("overdue" in m for m in world.logs), world.logs


def test_without_the_brains_tick_a_lost_leave_alarm_wedges_the_tour(world, make_brain):
    # What the tick is for: the same loss, with no tick, waits for ever.
    brain = at_goal_a_waiting_to_leave(world, make_brain)
    world.lose_alarms()
    world.advance(60.0)
    assert brain.run.index == 0


def test_a_timer_back_gets_the_pending_alarms_again_with_the_time_left(world, make_brain):
    brain = at_goal_a_waiting_to_leave(world, make_brain)
    left_at = world.t + 5.0
    world.advance(2.0)
    brain.on_service("timer", False)
    world.lose_alarms()
    brain.on_service("timer", True)
    leave = [c for c in world.named("set_alarm") if c[1].startswith("leave#")][-1]
    assert abs(leave[2] - 3.0) < 1e-6 and leave[3] == 1  # 3 s left of the 5
    world.advance(3.01)  # no tick: the timer's alarm does it, on time
    assert brain.run.index == 1 and abs(brain.run.records[0].left_s - left_at) < 0.02


def test_a_sound_duration_that_never_comes_times_out_even_with_the_timer_gone(world, make_brain):
    brain = started(world, make_brain, sound_timeout_s=2.0)
    world.drive(brain, (2.0, 0.0))
    brain.on_local_status(world.last_goal_id(), "arrived", "")
    assert world.named("play_sound")[-1][2] == "s_a"
    world.lose_alarms()  # sound and timer both restarted: no duration, no timeout alarm
    world.tick(2.0 + 1.0 + 3.0 + 1.0)  # timeout + grace, then sync 0 + leave 3 + grace
    assert brain.run.index == 1
    assert brain.run.records[0].action_s == 0.0


# --- a restarted brain ----------------------------------------------------------------------


def test_the_progress_follows_the_tour_and_goes_when_it_ends(world, make_brain):
    brain = started(world, make_brain)
    p = brain.progress()
    assert p["goal_index"] == 0 and p["state"] == "navigate_with_map" and p["tour_id"] == "t"
    assert [r["status"] for r in p["records"]] == ["active", "pending", "pending"]
    brain.on_command(Command("c", 2, "stop"))
    assert brain.progress() is None  # stopped: nothing to resume


def test_a_restarted_brain_resumes_the_goal_it_was_driving_to(world, make_brain):
    old = started(world, make_brain)
    world.drive(old, (2.0, 0.0))
    old.on_local_status(world.last_goal_id(), "arrived", "")
    world.advance(10.0)  # 'a' done; on the way to 'b'
    world.drive(old, (3.0, 0.0))
    assert old.run.index == 1 and old.state == "navigate_with_map"
    saved = saved_of(old)
    old_goal_id = world.last_goal_id()
    brain = restart(world, make_brain, saved)
    # First a preempt, before anything else drives; then the tour again, the same goal.
    assert world.calls[0] == ("preempt", "stop")
    assert world.named("fetch_tour") == [("fetch_tour", "")]
    assert brain.state == "navigate_with_map" and brain.run.index == 1
    goal = world.named("send_goal")[-1]
    assert goal[2] == (4.0, 0.0) and goal[1] > old_goal_id
    assert [r.status for r in brain.run.records] == ["reached", "active", "pending"]
    assert brain.run.records[0].arrived_s is not None  # the records carried over
    assert any("resuming tour 't' at goal 2/3" in m for m in world.logs), world.logs
    # And it goes on to the end.
    world.drive(brain, (4.0, 0.0))
    brain.on_local_status(goal[1], "arrived", "")
    world.drive(brain, (4.0, 3.0))
    brain.on_local_status(world.last_goal_id(), "arrived", "")
    assert brain.state == "idle" and world.states[-1].tour_completed
    assert brain.progress() is None


def test_a_brain_restarted_at_a_goal_goes_on_with_the_next_one(world, make_brain):
    old = at_goal_a_waiting_to_leave(world, make_brain)
    brain = restart(world, make_brain, saved_of(old))
    assert world.named("stop_sound")  # the clip of 'a' (if still playing) ends
    assert brain.run.records[0].status == "reached" and brain.run.index == 1
    assert world.named("send_goal")[-1][2] == (4.0, 0.0)


def test_a_resume_waits_for_the_map_and_the_planners(world, make_brain):
    old = started(world, make_brain)
    saved = saved_of(old)
    brain = restart(world, make_brain, saved, services=("timer", "map"))
    assert brain.state == "idle" and not world.named("fetch_tour")
    assert "once global_planner, local_planner up" in world.states[-1].detail
    assert brain.resume_pending
    up(brain, "global_planner", "local_planner")
    assert brain.state == "navigate_with_map" and brain.run.index == 0
    assert world.named("send_goal")[-1][2] == (2.0, 0.0)


def ignored(world, brain, why):
    assert brain.state == "idle" and brain.run is None and not world.named("send_goal")
    assert world.calls[0] == ("preempt", "stop")  # a preempt all the same
    lines = [m for m in world.logs if m.startswith("progress file ignored")]
    assert lines and why in lines[0], world.logs
    assert brain.progress() is None  # so the file goes


def test_a_stale_progress_is_ignored(world, make_brain):
    saved = saved_of(started(world, make_brain))
    brain = restart(world, make_brain, saved, wall_s=WALL + 601)
    ignored(world, brain, "stale: saved 601 s ago")


def test_a_progress_of_another_robot_or_another_tour_is_ignored(world, make_brain):
    old = started(world, make_brain)
    brain = restart(world, make_brain, saved_of(old, robot_id="other"))
    ignored(world, brain, "robot 'other'")
    saved = saved_of(old)
    world.tour = Tour("t", [g("a", 2.0, 0.0), g("b", 5.0, 0.0), g("c", 4.0, 3.0)])  # edited
    brain = restart(world, make_brain, saved)
    ignored(world, brain, "has changed")
    world.tour = Tour("other", list(GOALS))
    brain = restart(world, make_brain, saved)
    ignored(world, brain, "the tour is now 'other'")


def test_a_corrupt_progress_is_ignored_whole(world, make_brain):
    good = saved_of(started(world, make_brain))
    bad_index = copy.deepcopy(good)
    bad_index["goal_index"] = 7
    no_records = copy.deepcopy(good)
    del no_records["records"]
    bad_type = copy.deepcopy(good)
    bad_type["goals"][1]["x_m"] = "4.0"
    cases = [
        (bad_index, "goal_index: 7"),
        (no_records, "records: missing"),
        (bad_type, "goals[1].x_m"),
        ([1, 2], "expected a JSON object"),
    ]
    for saved, why in cases:
        brain = restart(world, make_brain, saved)
        ignored(world, brain, why)
    brain = restart(world, make_brain, None, read_error="p.json: corrupt, not JSON (...)")
    ignored(world, brain, "corrupt, not JSON")


def test_no_progress_starts_idle_after_a_preempt(world, make_brain):
    brain = restart(world, make_brain, None)
    assert brain.state == "idle" and world.calls[0] == ("preempt", "stop")
    assert "no saved progress: starting idle" in world.logs


def test_a_navigate_to_resumes_from_its_own_goal(world, make_brain):
    old = make_brain()
    old.on_start(None, WALL, "guia", "")
    up(old, *ALL)
    old.on_pose(0.0, 0.0, 0.0, world.t)
    old.on_command(Command("c", 1, "navigate_to", goal=(3.0, 1.0), use_map=False))
    brain = restart(world, make_brain, saved_of(old))
    assert not world.named("fetch_tour")
    assert brain.state == "free_navigation"
    assert world.named("send_goal")[-1][2:] == ((3.0, 1.0), False)

"""The brain's behaviour on a fake world: guide, skip, unreachable, blocked,
user mode, battery, presentation, and a machine file of one's own."""

import pytest
from guia_brain.core import Command
from guia_brain.ports import PLAN_NO_PATH, PLAN_START_BLOCKED, PortError, Tour
from guia_brain.safety import Obstacle
from guia_brain.tour import TourGoal


def g(gid, x, y, sound="", action=0.0, leave=0.0):
    return TourGoal(gid, x, y, sound, "vitrina", action, leave)


def start(world, brain, goals, pose=(0.0, 0.0, 0.0)):
    world.tour = Tour("t", goals)
    brain.on_pose(*pose, world.t)
    brain.on_command(Command("c", 1, "start_guide"))


def arrive(world, brain, at):
    goal_id = world.last_goal_id()
    world.drive(brain, at)
    brain.on_local_status(goal_id, "arrived", "")


def test_tour_skips_reached_goals_plans_each_leg_and_finishes(world, make_brain):
    brain = make_brain()
    start(world, brain, [g("entrada", 0.1, 0.0), g("a", 2.0, 0.0), g("b", 2.0, 2.0)])
    assert world.named("fetch_tour") == [("fetch_tour", "")]
    assert brain.run.records[0].status == "skipped"  # already there (0.1 m < 0.2 m)
    assert world.named("plan")[-1][2] == (2.0, 0.0)
    arrive(world, brain, (2.0, 0.0))
    assert brain.state == "navigate_with_map"
    assert world.named("plan")[-1][2] == (2.0, 2.0)  # left at once: no action, no wait
    arrive(world, brain, (2.0, 2.0))
    assert brain.state == "idle"
    assert [r.status for r in brain.run.records] == ["skipped", "reached", "reached"]
    final = world.states[-1]
    assert final.tour_finished and final.tour_completed and final.goal_count == 3
    assert world.named("ack") == [("ack", 1, True, "")]


def test_a_resent_command_gets_its_first_answer_and_is_not_carried_out_twice(world, make_brain):
    brain = make_brain()
    start(world, brain, [g("a", 2.0, 0.0), g("b", 4.0, 0.0)])
    plans = len(world.named("plan"))
    brain.on_command(Command("c", 1, "start_guide"))  # the console's retry: its ack was slow
    assert world.named("ack") == [("ack", 1, True, ""), ("ack", 1, True, "")]
    assert len(world.named("fetch_tour")) == 1 and len(world.named("plan")) == plans
    brain.on_command(Command("c", 2, "start_guide"))  # a new command is judged afresh
    assert world.named("ack")[-1][:3] == ("ack", 2, False)
    brain.on_command(Command("other", 1, "start_guide"))  # seq is per console
    assert world.named("ack")[-1][:3] == ("ack", 1, False)
    # A console restarted under the same id counts from 1 again: another stamp, another command.
    brain.on_command(Command("c", 1, "start_guide", stamp_s=5.0))
    assert world.named("ack")[-1][:3] == ("ack", 1, False)


def test_a_tour_started_before_the_first_pose_waits_for_it(world, make_brain):
    brain = make_brain()
    world.tour = Tour("t", [g("a", 2.0, 0.0)])
    brain.on_command(Command("c", 1, "start_guide"))  # no pose yet (a still base is quiet)
    assert brain.state == "guide" and not world.named("plan")
    assert not world.states[-1].tour_finished
    brain.on_pose(0.0, 0.0, 0.0, world.t)
    assert brain.state == "navigate_with_map"
    assert world.named("plan")[-1][2] == (2.0, 0.0)


def test_a_tour_whose_base_never_sends_a_pose_fails_with_why(world, make_brain):
    brain = make_brain()
    world.tour = Tour("t", [g("a", 2.0, 0.0)])
    brain.on_command(Command("c", 1, "start_guide"))
    world.advance(6.0)
    assert brain.state == "error"  # as any tour that cannot run
    assert any("no pose from the base" in i[2] for i in world.named("incident")), world.calls


def test_tour_is_reread_at_each_start(world, make_brain):
    brain = make_brain()
    start(world, brain, [g("a", 1.0, 0.0)])
    arrive(world, brain, (1.0, 0.0))
    world.tour = Tour("t2", [g("z", 1.0, 0.0), g("y", 3.0, 0.0)])
    brain.on_command(Command("c", 2, "start_guide", tour_path="other.xml"))
    assert world.named("fetch_tour")[-1] == ("fetch_tour", "other.xml")
    assert brain.run.tour_id == "t2" and brain.run.current.id == "y"


def test_status_of_an_old_goal_is_ignored(world, make_brain):
    brain = make_brain()
    start(world, brain, [g("a", 1.0, 0.0), g("b", 3.0, 0.0)])
    old = world.last_goal_id()
    arrive(world, brain, (1.0, 0.0))
    brain.on_local_status(old, "arrived", "")  # duplicate: must not skip goal b
    assert brain.run.current.id == "b" and brain.run.records[1].status == "active"


def test_unreachable_goal_reduces_safety_then_is_reported_and_skipped(world, make_brain):
    brain = make_brain(max_safety_reductions=2)
    world.plan_status[(2.0, 0.0)] = [PLAN_NO_PATH] * 3
    start(world, brain, [g("walled", 2.0, 0.0), g("next", 0.0, 3.0)])
    assert len(world.named("reduce_safety")) == 2
    assert len([c for c in world.named("plan") if c[2] == (2.0, 0.0)]) == 3
    incidents = world.named("incident")
    assert incidents[0][1] == "unreachable" and "walled" in incidents[0][2]
    assert world.named("restore_safety")
    assert brain.state == "navigate_with_map" and brain.run.current.id == "next"
    arrive(world, brain, (0.0, 3.0))
    assert [r.status for r in brain.run.records] == ["unreachable", "reached"]
    assert world.states[-1].tour_completed


def test_planner_down_falls_back_to_free_navigation(world, make_brain):
    brain = make_brain()

    def down(start, goal):
        raise PortError("no reply from global_planner/plan")

    world.plan = down
    start(world, brain, [g("a", 2.0, 0.0)])
    assert brain.state == "free_navigation"
    assert world.named("send_goal")[-1][3] is False  # no path: local planner only
    arrive(world, brain, (2.0, 0.0))
    assert brain.state == "idle" and brain.run.records[0].status == "reached"


def test_blocked_asks_to_pass_escapes_replans_then_gives_up(world, make_brain):
    brain = make_brain(max_blocked_attempts=2, blocked_wait_s=3.0, escape_s=1.0)
    start(world, brain, [g("a", 4.0, 0.0), g("b", 0.0, 4.0)])
    plans = len(world.named("plan"))
    brain.on_local_status(world.last_goal_id(), "blocked", "no way around")
    assert brain.state == "blocked"
    assert world.named("play_sound")[-1][2] == "paso_por_favor"
    world.advance(3.05)
    assert world.named("teleop")[-1][1] == "back"  # nothing behind: back off
    world.advance(1.0)
    assert world.named("teleop")[-1][1] == "stop"
    assert brain.state == "navigate_with_map" and len(world.named("plan")) == plans + 1
    brain.on_local_status(world.last_goal_id(), "blocked", "still")
    world.advance(4.1)
    brain.on_local_status(world.last_goal_id(), "blocked", "still")
    # Third time: incident, goal skipped, on with the next.
    assert world.named("incident")[-1][1] == "blocked"
    assert brain.run.records[0].status == "unreachable"
    assert brain.state == "navigate_with_map" and brain.run.current.id == "b"


def test_a_start_in_a_safety_band_is_blocked_not_every_goal_unreachable(world, make_brain):
    brain = make_brain(max_safety_reductions=1, blocked_wait_s=3.0, escape_s=1.0)
    world.plan_status[(4.0, 0.0)] = [PLAN_START_BLOCKED, PLAN_START_BLOCKED]
    start(world, brain, [g("a", 4.0, 0.0), g("b", 0.0, 4.0)])
    assert brain.state == "blocked", "the start is the problem, not goal a"
    assert brain.run.records[0].status != "unreachable"
    world.advance(3.05)
    assert world.named("teleop")[-1][1] == "back"
    world.advance(1.0)  # escaped, planned again: from here it works
    assert brain.state == "navigate_with_map" and brain.run.current.id == "a"
    assert world.named("send_goal")[-1][2] == (4.0, 0.0)


@pytest.mark.parametrize(
    ("obstacles", "move"),
    [
        ([Obstacle(0.5, 0.0, 0.1)], "back"),  # ahead: back off
        ([Obstacle(-0.3, 0.0, 0.15)], "forward"),  # touching behind: away from it
        ([Obstacle(0.45, 0.0, 0.1), Obstacle(-0.5, 0.0, 0.1)], "spin_left"),  # both ways shut
    ],
)
def test_escape_moves_away_from_what_blocks(world, make_brain, obstacles, move):
    brain = make_brain(blocked_wait_s=3.0)
    start(world, brain, [g("a", 4.0, 0.0)])
    brain.on_obstacles(obstacles)
    brain.on_local_status(world.last_goal_id(), "blocked", "")
    world.advance(3.05)
    assert world.named("teleop")[-1][1] == move


def test_watchdog_calls_it_blocked_when_not_moving(world, make_brain):
    brain = make_brain(stuck_timeout_s=5.0, cycle_s=0.5)
    start(world, brain, [g("a", 4.0, 0.0)])
    world.advance(4.0)
    assert brain.state == "navigate_with_map"
    world.advance(1.6)
    assert brain.state == "blocked" and "not moving" in brain.detail


def test_user_takeover_preempts_at_once_and_forwards_teleop(world, make_brain):
    brain = make_brain()
    start(world, brain, [g("a", 4.0, 0.0)])
    world.drive(brain, (1.0, 0.0))
    n = len(world.calls)
    brain.on_command(Command("c", 2, "set_mode", user_mode=True))
    after = [c[0] for c in world.calls[n:]]
    assert after[:2] == ["preempt", "stop_base"]
    assert world.named("preempt")[-1][1] == "user_takeover"
    assert brain.state == "user" and world.states[-1].user_mode
    assert world.states[-1].tour_finished and not world.states[-1].tour_completed
    brain.on_command(Command("c", 3, "teleop", move="forward", speed_fraction=0.5))
    assert world.named("teleop")[-1] == ("teleop", "forward")
    assert world.named("ack")[-1] == ("ack", 3, True, "")


def test_teleop_into_a_sensed_obstacle_is_refused_with_the_reason(world, make_brain):
    brain = make_brain(teleop_min_clearance_m=0.4)
    brain.on_pose(0.0, 0.0, 0.0, 0.0)
    brain.on_command(Command("c", 1, "set_mode", user_mode=True))
    brain.on_obstacles([Obstacle(0.72, 0.05, 0.2)])  # 0.32 m ahead of the robot's edge
    brain.on_command(Command("c", 2, "teleop", move="forward"))
    ack = world.named("ack")[-1]
    assert ack[2] is False and ack[3].startswith("obstacle ahead at 0.32 m")
    assert not [c for c in world.named("teleop") if c[1] == "forward"]
    brain.on_command(Command("c", 3, "teleop", move="back"))
    brain.on_command(Command("c", 4, "teleop", move="spin_left"))
    assert [a[2] for a in world.named("ack")[-2:]] == [True, True]


def test_forward_teleop_is_stopped_when_an_obstacle_appears(world, make_brain):
    brain = make_brain()
    brain.on_pose(0.0, 0.0, 0.0, 0.0)
    brain.on_command(Command("c", 1, "set_mode", user_mode=True))
    brain.on_command(Command("c", 2, "teleop", move="forward"))
    brain.on_obstacles([Obstacle(0.5, 0.0, 0.1)])
    assert world.named("stop_base")[-1][1].startswith("teleop stopped")


@pytest.mark.parametrize(
    ("cmd", "reason"),
    [
        (Command("c", 9, "teleop", move="forward"), "not in user mode (state 'idle')"),
        (Command("c", 9, "set_pose"), "set_pose without a pose"),
        (Command("c", 9, "navigate_to"), "navigate_to without a goal"),
        (Command("c", 9, "teleop", move="moonwalk"), "unknown teleop move 'moonwalk'"),
        (Command("c", 9, "dance"), "unknown command 'dance'"),
    ],
)
def test_commands_refused_with_a_reason(world, make_brain, cmd, reason):
    make_brain().on_command(cmd)
    assert world.named("ack")[-1] == ("ack", 9, False, reason)


def test_start_guide_in_user_mode_is_refused(world, make_brain):
    brain = make_brain()
    brain.on_command(Command("c", 1, "set_mode", user_mode=True))
    brain.on_command(Command("c", 2, "start_guide"))
    ack = world.named("ack")[-1]
    assert ack[2] is False and "state 'user' does not accept 'start_guide'" in ack[3]


def test_set_pose_and_relocalize_go_to_the_localizer(world, make_brain):
    brain = make_brain()
    brain.on_command(Command("c", 1, "set_pose", pose=(1.0, 2.0, 0.5)))
    assert world.named("set_pose") == [("set_pose", 1.0, 2.0, 0.5)]
    brain.on_command(Command("c", 2, "relocalize"))
    assert world.named("relocalize") == [("relocalize", "console:c")]


def test_a_lost_robot_stops_asks_for_help_and_goes_on_once_found(world, make_brain):
    brain = make_brain()
    start(world, brain, [g("a", 2.0, 0.0), g("b", 4.0, 0.0)])
    brain.on_localization("tracking", "converged")
    assert brain.state == "navigate_with_map"
    goals = len(world.named("send_goal"))
    brain.on_localization("lost", "readings do not match the map")
    assert brain.state == "lost"
    assert ("preempt", "stop") in world.calls and world.named("stop_base")[-1][1] == (
        "localization lost"
    )
    assert world.named("incident")[-1][1] == "lost"
    assert world.states[-1].localization == "lost"
    brain.on_localization("relocalizing", "global localization")  # still not driving
    assert brain.state == "lost" and len(world.named("send_goal")) == goals
    brain.on_localization("tracking", "converged")
    assert brain.state == "navigate_with_map"
    assert world.named("send_goal")[-1][2] == (2.0, 0.0)  # the same goal again
    arrive(world, brain, (2.0, 0.0))
    arrive(world, brain, (4.0, 0.0))
    assert brain.state == "idle" and brain.run.records[0].status == "reached"


def test_no_leg_starts_while_lost(world, make_brain):
    brain = make_brain()
    brain.on_localization("relocalizing", "asked by console")
    start(world, brain, [g("a", 2.0, 0.0)])
    assert brain.state == "lost" and world.named("send_goal") == []
    brain.on_localization("tracking", "converged")
    assert brain.state == "navigate_with_map" and len(world.named("send_goal")) == 1


def test_lost_at_a_goal_lets_its_action_end_and_stops_before_the_next_leg(world, make_brain):
    brain = make_brain()
    start(world, brain, [g("a", 2.0, 0.0, leave=3.0), g("b", 4.0, 0.0)])
    arrive(world, brain, (2.0, 0.0))
    brain.on_localization("lost", "kidnapped")
    assert brain.state == "navigate_with_map"  # at the exhibit, waiting: not moving anyway
    goals = len(world.named("send_goal"))
    world.advance(5.0)
    assert brain.state == "lost" and len(world.named("send_goal")) == goals


def test_navigate_to_free_uses_the_local_planner_only(world, make_brain):
    brain = make_brain()
    brain.on_pose(0.0, 0.0, 0.0, 0.0)
    brain.on_command(Command("c", 1, "navigate_to", goal=(3.0, 1.0), use_map=False))
    assert brain.state == "free_navigation" and not world.named("plan")
    arrive(world, brain, (3.0, 1.0))
    assert brain.state == "idle"


def test_low_battery_charges_and_resumes_the_same_goal(world, make_brain):
    brain = make_brain(charger_x_m=0.0, charger_y_m=-2.0, battery_low_fraction=0.25)
    start(world, brain, [g("a", 4.0, 0.0), g("b", 4.0, 3.0)])
    world.drive(brain, (2.0, 0.0))
    brain.on_battery(0.2, False)
    assert world.named("preempt")[-1][1] == "charge"
    assert brain.state == "charging" and world.named("plan")[-1][2] == (0.0, -2.0)
    assert world.named("incident")[-1][1] == "battery_low"
    assert world.named("play_sound")[-1][2] == "bateria_baja"
    arrive(world, brain, (0.0, -2.0))
    assert brain.at_charger and brain.state == "charging"
    brain.on_battery(0.5, True)
    assert brain.state == "charging"
    brain.on_battery(0.96, True)
    assert brain.state == "navigate_with_map" and brain.run.current.id == "a"
    assert world.named("plan")[-1][2] == (4.0, 0.0) and brain.charges == 1
    arrive(world, brain, (4.0, 0.0))
    arrive(world, brain, (4.0, 3.0))
    assert [r.status for r in brain.run.records] == ["reached", "reached"]


def test_tour_that_cannot_load_goes_to_error_with_an_incident(world, make_brain):
    brain = make_brain()
    world.tour_error = "map/tour: tour.xml:3: unclosed tag"
    brain.on_pose(0.0, 0.0, 0.0, 0.0)
    brain.on_command(Command("c", 1, "start_guide"))
    assert brain.state == "error"
    assert any("unclosed tag" in c[2] for c in world.named("incident"))
    brain.on_command(Command("c", 2, "stop"))
    assert brain.state == "idle"


def test_presentation_moves_and_talks_then_returns_to_idle(world, make_brain):
    brain = make_brain(teleop_timeout_s=0.5)
    brain.on_command(Command("c", 1, "start_presentation", name="short"))
    assert brain.state == "presentation"
    assert world.named("play_sound")[-1][2] == "bienvenida"
    assert world.named("teleop")[-1][1] == "spin_left"
    world.advance(1.0)
    assert len([c for c in world.named("teleop") if c[1] == "spin_left"]) >= 4  # repeated
    world.advance(1.1)
    assert brain.state == "idle" and world.named("teleop")[-1][1] == "stop"


def test_a_machine_file_of_ones_own_changes_behaviour(world, make_brain, tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(
        """initial = "idle"
[states.idle]
action = "idle"
transitions.start_guide = { next = "guide", action = "load_tour" }
[states.guide]
action = "next_goal"
transitions.goal_ready = "navigate_with_map"
transitions.tour_done = { next = "idle", action = "finish_tour" }
transitions.tour_failed = "idle"
[states.navigate_with_map]
action = "navigate_with_map"
transitions.arrived = { action = "at_goal" }
transitions.action_due = { action = "start_goal_action" }
transitions.leave = { next = "guide", action = "leave_goal" }
transitions.unreachable = { next = "guide", action = "skip_goal" }
"""
    )
    brain = make_brain(machine=str(path))
    brain.on_command(Command("c", 9, "set_mode", user_mode=True))
    assert world.named("ack")[-1][2] is False  # this machine has no user mode
    start(world, brain, [g("a", 1.0, 0.0)])
    arrive(world, brain, (1.0, 0.0))
    assert brain.state == "idle" and brain.run.records[0].status == "reached"


def test_guide_asked_while_charging_starts_once_charged(world, make_brain):
    brain = make_brain(charger_x_m=0.0, charger_y_m=0.0)
    brain.on_pose(0.0, 0.0, 0.0, 0.0)
    brain.on_battery(0.1, False)
    assert brain.state == "charging" and brain.at_charger  # already at the station
    world.tour = Tour("t", [g("a", 2.0, 0.0)])
    brain.on_command(Command("c", 1, "start_guide"))
    assert world.named("ack")[-1][2] is True and brain.state == "charging"
    brain.on_battery(0.97, True)
    assert brain.state == "navigate_with_map" and brain.run.current.id == "a"


def test_bumper_stops_at_once_and_counts_as_blocked(world, make_brain):
    brain = make_brain()
    start(world, brain, [g("a", 4.0, 0.0)])
    brain.on_bumpers([False, True, False])
    assert world.named("stop_base")[0][1] == "bumper [1] pressed"
    assert world.named("incident")[-1][1] == "bumper"
    assert brain.state == "blocked"
    brain.on_bumpers([False, True, False])  # still pressed: one incident only
    assert len(world.named("incident")) == 1
    brain.on_bumpers([False, False, False])
    brain.on_bumpers([True, False, False])
    assert len(world.named("incident")) == 2


def test_blocked_then_retry_keeps_an_action_already_started(world, make_brain):
    brain = make_brain(sound_timeout_s=100.0, blocked_wait_s=3.0, escape_s=1.5)
    start(world, brain, [g("a", 5.0, 0.0, sound="vitrina1", action=-4.0)])
    world.drive(brain, (3.5, 0.0))  # ETA 3 s at 0.5 m/s: the action starts
    assert len(world.named("play_sound")) == 1
    brain.on_local_status(world.last_goal_id(), "blocked", "")
    world.advance(3.05 + 1.6)  # wait, escape, retry
    assert brain.state == "navigate_with_map"
    world.drive(brain, (5.0, 0.0))
    plays = [c for c in world.named("play_sound") if c[2] == "vitrina1"]
    assert len(plays) == 1  # not said twice


def test_battery_low_while_waiting_at_a_goal_counts_it_reached(world, make_brain):
    brain = make_brain(charger_x_m=0.0, charger_y_m=0.0, sound_timeout_s=100.0)
    start(world, brain, [g("a", 2.0, 0.0, sound="vitrina1", leave=5.0), g("b", 2.0, 2.0)])
    arrive(world, brain, (2.0, 0.0))
    brain.on_battery(0.1, False)
    assert brain.state == "charging"
    assert brain.run.records[0].status == "reached" and brain.run.current.id == "b"


def test_no_charging_at_the_station_is_reported_once(world, make_brain):
    brain = make_brain(charger_x_m=0.0, charger_y_m=0.0)
    brain.on_pose(0.0, 0.0, 0.0, 0.0)
    brain.on_battery(0.1, False)
    brain.on_battery(0.1, False)
    assert [c[1] for c in world.named("incident")].count("not_charging") == 1


def test_a_plan_query_that_times_out_once_is_retried(world, make_brain):
    brain = make_brain()
    calls = []
    real = world.plan

    def flaky(start, goal):
        calls.append(goal)
        if len(calls) == 1:
            raise PortError("no reply from global_planner/plan within 3.0 s")
        return real(start, goal)

    world.plan = flaky
    start(world, brain, [g("a", 2.0, 0.0)])
    assert brain.state == "navigate_with_map" and len(calls) == 2


def test_stopped_by_something_in_the_robot_zone_becomes_blocked(world, make_brain):
    brain = make_brain(stopped_grace_s=3.0)
    start(world, brain, [g("a", 4.0, 0.0)])
    gid = world.last_goal_id()
    brain.on_local_status(gid, "stopped", "obstacle inside the robot zone")
    world.advance(2.0)
    brain.on_local_status(gid, "following", "")  # it went away: no escape
    world.advance(2.0)
    assert brain.state == "navigate_with_map"
    brain.on_local_status(gid, "stopped", "obstacle inside the robot zone")
    world.advance(3.1)
    assert brain.state == "blocked" and "robot zone" in brain.detail

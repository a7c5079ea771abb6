"""guia-brain as a black box (with the real guia-timer): the probe plays the map
service, the global planner, the local planner, the base and the sound service."""

from __future__ import annotations

import threading
import time

import pytest
from guia.base.v1 import base_pb2
from guia.brain.v1 import brain_pb2
from guia.common.v1 import common_pb2
from guia.map.v1 import map_pb2
from guia.nav.v1 import nav_pb2
from guia.sound.v1 import sound_pb2
from guia_mesh import STREAM
from guia_testing.brain_world import FakeNav, command
from guia_testing.messages import localized


def pose(probe, x, y, yaw=0.0):
    probe.publish("localizer/pose", localized(x, y, yaw), qos=STREAM)


@pytest.fixture
def brain(service, probe, tmp_path):
    service("guia-timer")
    return service(
        "guia-brain",
        "--sound-timeout-s=5",
        "--cycle-s=0.5",
        f"--progress-file={tmp_path / 'progress.json'}",
    )


def test_guide_plans_each_leg_plays_the_sound_and_waits_sync_plus_leave(brain, probe):
    nav = FakeNav(
        probe,
        [
            ("entrada", 0.0, 0.0, "bienvenida", 0, 0),
            ("v1", 2.0, 0.0, "vitrina1", 0.0, 0.5),
            ("v2", 2.0, 2.0, "", 0.0, 0.0),
        ],
    )
    states = probe.collect("brain/state", brain_pb2.BrainState)
    acks = probe.collect("brain/command_ack", brain_pb2.CommandAck)
    goals = probe.collect("local_planner/goal", nav_pb2.NavGoal)
    plays = probe.collect("sound/play", sound_pb2.SoundRequest)
    pose(probe, 0.0, 0.0)
    time.sleep(0.2)
    command(probe, 1, start_guide=brain_pb2.StartGuide())
    ack = acks.wait(lambda a: a.seq == 1)
    assert ack.accepted, ack.reason
    g1 = goals.wait()
    assert (g1.goal.x_m, g1.goal.y_m) == (2.0, 0.0) and len(g1.path.waypoints) == 2
    assert nav.tour_requests and nav.plans[0].goal.x_m == 2.0
    pose(probe, 2.0, 0.0)
    probe.publish(
        "local_planner/status",
        nav_pb2.LocalStatus(goal_id=g1.goal_id, state=nav_pb2.LOCAL_STATE_ARRIVED),
    )
    play = plays.wait(lambda p: p.sound_id == "vitrina1")
    t_play = time.monotonic()
    probe.publish(
        "sound/duration",
        sound_pb2.SoundDuration(request_id=play.request_id, sound_id="vitrina1", duration_s=1.0),
    )
    g2 = goals.wait(lambda g: g.goal_id != g1.goal_id, timeout_s=5.0)
    waited = time.monotonic() - t_play
    assert 1.3 <= waited < 2.5  # sync 1.0 + leave 0.5
    assert (g2.goal.x_m, g2.goal.y_m) == (2.0, 2.0)
    pose(probe, 2.0, 2.0)
    probe.publish(
        "local_planner/status",
        nav_pb2.LocalStatus(goal_id=g2.goal_id, state=nav_pb2.LOCAL_STATE_ARRIVED),
    )
    done = states.wait(lambda s: s.tour_finished, timeout_s=5.0)
    assert done.tour_completed and done.state == "idle"
    assert [(g.id, g.status) for g in done.goals] == [
        ("entrada", "skipped"),
        ("v1", "reached"),
        ("v2", "reached"),
    ]
    v1 = done.goals[1]
    assert v1.left_s - v1.arrived_s == pytest.approx(1.5, abs=0.3)
    assert v1.action_s == 1.0


def test_unreachable_goal_is_an_incident_and_the_tour_goes_on(brain, probe):
    nav = FakeNav(
        probe, [("walled", 3.0, 0.0, "", 0, 0), ("ok", 0.0, 3.0, "", 0, 0)], blocked_goal=(3.0, 0.0)
    )
    incidents = probe.collect("incidents", common_pb2.Incident)
    goals = probe.collect("local_planner/goal", nav_pb2.NavGoal)
    pose(probe, 0.0, 0.0)
    time.sleep(0.2)
    command(probe, 1, start_guide=brain_pb2.StartGuide())
    inc = incidents.wait(lambda i: i.kind == "unreachable")
    assert "walled" in inc.detail and inc.source == "brain" and inc.error.code == 420
    g = goals.wait()
    assert (g.goal.x_m, g.goal.y_m) == (0.0, 3.0)
    assert [s.change for s in nav.safety][:2] == [map_pb2.SAFETY_CHANGE_REDUCE] * 2
    assert nav.safety[-1].change == map_pb2.SAFETY_CHANGE_RESTORE


def test_user_takeover_preempts_at_once_and_unsafe_teleop_is_refused(brain, probe):
    FakeNav(probe, [("far", 5.0, 0.0, "", 0, 0)])
    acks = probe.collect("brain/command_ack", brain_pb2.CommandAck)
    preempts = probe.collect("brain/preempt", nav_pb2.Preempt)
    teleops = probe.collect("base/teleop", base_pb2.TeleopCommand)
    goals = probe.collect("local_planner/goal", nav_pb2.NavGoal)
    pose(probe, 0.0, 0.0)
    time.sleep(0.2)
    command(probe, 1, start_guide=brain_pb2.StartGuide())
    goals.wait()
    t0 = time.monotonic()
    command(probe, 2, set_mode=brain_pb2.SetMode(mode=brain_pb2.MODE_USER))
    p = preempts.wait()
    assert p.reason == nav_pb2.PREEMPT_REASON_USER_TAKEOVER
    assert time.monotonic() - t0 < 0.2
    assert acks.wait(lambda a: a.seq == 2).accepted
    obstacles = base_pb2.SensedObstacles()
    o = obstacles.obstacles.add(radius_m=0.1)
    o.center.x_m, o.center.y_m = 0.5, 0.0
    probe.publish("sensors/obstacles", obstacles, qos=STREAM)
    time.sleep(0.2)
    command(probe, 3, teleop=base_pb2.TeleopCommand(move=base_pb2.TELEOP_MOVE_FORWARD))
    refused = acks.wait(lambda a: a.seq == 3)
    assert not refused.accepted and refused.reason.startswith("obstacle ahead at 0.20 m")
    assert refused.error.code == 402
    command(probe, 4, teleop=base_pb2.TeleopCommand(move=base_pb2.TELEOP_MOVE_SPIN_LEFT))
    assert acks.wait(lambda a: a.seq == 4).accepted
    assert teleops.wait().move == base_pb2.TELEOP_MOVE_SPIN_LEFT


def test_bad_commands_are_refused_with_reasons_and_the_brain_lives(brain, probe):
    acks = probe.collect("brain/command_ack", brain_pb2.CommandAck)
    command(probe, 1)
    command(probe, 2, teleop=base_pb2.TeleopCommand(move=base_pb2.TELEOP_MOVE_FORWARD))
    command(probe, 3, set_mode=brain_pb2.SetMode())
    probe.publish_raw("brain/command", b"\x01\x02garbage")
    command(probe, 4, set_pose=brain_pb2.SetPose())
    by_seq = {a.seq: a for a in acks.wait_count(4)}
    assert by_seq[1].reason == "empty command (no command field set)"
    assert by_seq[2].reason == "not in user mode (state 'idle')"
    assert "without a mode" in by_seq[3].reason
    assert by_seq[4].reason == "set_pose without a pose"
    assert not any(a.accepted for a in by_seq.values())
    assert brain.running


def test_a_bad_machine_file_is_refused_at_start(tmp_path):
    import subprocess
    import sys

    bad = tmp_path / "m.toml"
    bad.write_text(
        'initial = "idle"\n[states.idle]\naction = "idle"\ntransitions.user_mode = "usr"\n'
    )
    out = subprocess.run(
        [sys.executable, "-m", "guia_brain.main", f"--machine={bad}", "--no-multicast-scouting"],
        capture_output=True,
        text=True,
        timeout=20,
    )
    assert out.returncode == 2
    assert f"{bad}:4: state 'idle', transition 'user_mode': unknown next state 'usr'" in out.stderr


def drive(probe, path, *, period_s: float = 0.05):
    """Publishes `path(t)` as the base's pose every `period_s` until the returned stop() is called."""
    done = threading.Event()

    def loop():
        t0 = time.monotonic()
        while not done.wait(period_s):
            x, y = path(time.monotonic() - t0)
            pose(probe, x, y)

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()

    def stop():
        done.set()
        thread.join()

    return stop


def test_a_base_that_drives_in_circles_is_noticed_and_the_blocked_ladder_runs(
    service, probe, tmp_path
):
    import math

    service("guia-timer")
    service(
        "guia-brain",
        f"--progress-file={tmp_path / 'progress.json'}",
        "--cycle-s=0.2",
        "--progress-min-m=0.5",
        "--progress-window-s=2.0",
        "--blocked-wait-s=30",
    )
    FakeNav(probe, [("far", 6.0, 0.0, "", 0, 0), ("next", 0.0, 6.0, "", 0, 0)])
    states = probe.collect("brain/state", brain_pb2.BrainState)
    plays = probe.collect("sound/play", sound_pb2.SoundRequest)
    stops = probe.collect("base/stop", base_pb2.StopCommand)
    goals = probe.collect("local_planner/goal", nav_pb2.NavGoal)
    pose(probe, 0.0, 0.0)
    time.sleep(0.2)
    command(probe, 1, start_guide=brain_pb2.StartGuide())
    goal = goals.wait()
    # Moving on, at 0.3 m/s straight to the goal: progress, for twice the window.
    stop = drive(probe, lambda t: (0.3 * t, 0.0))
    time.sleep(4.0)
    stop()
    assert not any(s.state == "blocked" for s in states.messages), [
        s.detail for s in states.messages
    ]
    # Then round and round a 0.6 m circle beside the path at 0.38 m/s: moving,
    # never 0.5 m nearer the goal (the remaining length stays above 4.9 m).
    stop = drive(probe, lambda t: (1.2 + 0.6 * math.sin(t * 0.63), 1.0 - 0.6 * math.cos(t * 0.63)))
    t0 = time.monotonic()
    blocked = states.wait(lambda s: s.state == "blocked", timeout_s=8.0)
    noticed_s = time.monotonic() - t0
    stop()
    assert "no progress" in blocked.detail, blocked.detail
    assert noticed_s < 2.0 + 2 * 0.2 + 1.0, noticed_s  # the window, two cycles, the mesh
    # The ladder: the base stopped, the robot asks to pass.
    assert stops.wait().reason
    assert plays.wait(lambda p: p.sound_id == "paso_por_favor")
    assert goal.goal.x_m == 6.0

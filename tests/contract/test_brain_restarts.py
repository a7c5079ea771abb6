"""guia-brain as a black box through restarts (with the real guia-timer): the brain
SIGKILLed mid-tour and started again, a local planner going and coming back, a
corrupt progress file, a timer killed with an alarm in flight. The probe plays the
map service, the planners, the localizer and the base, and declares the liveliness
tokens of the services it plays (`alive/<name>`, real Zenoh tokens)."""

from __future__ import annotations

import json
import signal
import threading
import time

import pytest
from guia.brain.v1 import brain_pb2
from guia.common.v1 import common_pb2
from guia.nav.v1 import nav_pb2
from guia.sound.v1 import sound_pb2
from guia_mesh import STREAM
from guia_testing.brain_world import FakeNav, command, token
from guia_testing.messages import localized

GOALS = [("a", 2.0, 0.0, "sa", 0.0, 1.0), ("b", 4.0, 0.0, "", 0.0, 0.0), ("c", 4.0, 3.0, "", 0, 0)]


def arrived(probe, goal_id):
    probe.publish(
        "local_planner/status",
        nav_pb2.LocalStatus(goal_id=goal_id, state=nav_pb2.LOCAL_STATE_ARRIVED),
    )


class Localizer:
    """Publishes the pose every 0.1 s (as the localizer does while the robot moves)."""

    def __init__(self, probe, x, y):
        self.xy = (x, y)
        self._done = threading.Event()

        def loop():
            while not self._done.wait(0.1):
                probe.publish("localizer/pose", localized(*self.xy), qos=STREAM)

        self._thread = threading.Thread(target=loop, daemon=True)
        self._thread.start()

    def stop(self):
        self._done.set()
        self._thread.join()


@pytest.fixture
def localizer(probe):
    loc = Localizer(probe, 0.0, 0.0)
    yield loc
    loc.stop()


def brain_args(tmp_path, *extra):
    return (f"--progress-file={tmp_path / 'progress.json'}", "--cycle-s=0.2", *extra)


def saved(tmp_path):
    path = tmp_path / "progress.json"
    return json.loads(path.read_text()) if path.exists() else None


def wait_for(predicate, timeout_s=5.0, what="condition"):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"no {what} within {timeout_s} s"
        time.sleep(0.02)


def test_a_brain_killed_mid_tour_resumes_at_the_same_goal(service, probe, localizer, tmp_path):
    tokens = [token(probe, n) for n in ("map", "global_planner", "local_planner")]
    FakeNav(probe, GOALS)
    states = probe.collect("brain/state", brain_pb2.BrainState)
    goals = probe.collect("local_planner/goal", nav_pb2.NavGoal)
    preempts = probe.collect("brain/preempt", nav_pb2.Preempt)
    plays = probe.collect("sound/play", sound_pb2.SoundRequest)
    service("guia-timer")
    brain = service("guia-brain", *brain_args(tmp_path))
    time.sleep(0.3)
    command(probe, 1, start_guide=brain_pb2.StartGuide())
    to_a = goals.wait(lambda g: g.goal.x_m == 2.0)
    localizer.xy = (2.0, 0.0)
    time.sleep(0.3)
    arrived(probe, to_a.goal_id)
    play = plays.wait(lambda p: p.sound_id == "sa")
    probe.publish(
        "sound/duration", sound_pb2.SoundDuration(request_id=play.request_id, duration_s=0.5)
    )
    to_b = goals.wait(lambda g: g.goal.x_m == 4.0 and g.goal.y_m == 0.0, timeout_s=5.0)
    localizer.xy = (3.0, 0.0)
    wait_for(lambda: (saved(tmp_path) or {}).get("goal_index") == 1, what="progress at goal 2")
    assert saved(tmp_path)["state"] == "navigate_with_map"

    brain.signal(signal.SIGKILL)
    brain.proc.wait(5)
    probe.wait_alive("brain", 5, present=False)
    n_goals, n_preempts, n_states = len(goals), len(preempts), len(states)
    again = service("guia-brain", *brain_args(tmp_path))

    resumed = goals.wait(lambda g: True, after=n_goals, timeout_s=10.0)
    assert (resumed.goal.x_m, resumed.goal.y_m) == (4.0, 0.0)  # the goal it was driving to
    assert resumed.goal_id > to_b.goal_id  # no status of the old goal can match it
    # A preempt first: nothing left over from before drives.
    preempts.wait(after=n_preempts)
    first_goal_at = goals.stamps[goals.messages.index(resumed)]
    assert preempts.stamps[n_preempts] <= first_goal_at
    state = states.wait(lambda s: s.state == "navigate_with_map", after=n_states)
    assert state.goal_index == 1 and state.tour_id == "t1"
    assert [(r.id, r.status) for r in state.goals] == [
        ("a", "reached"),
        ("b", "active"),
        ("c", "pending"),
    ]
    assert "resuming tour 't1' at goal 2/3 ('b'; was 'navigate_with_map')" in again.log_text()
    # On to the end; the finished tour clears the file.
    localizer.xy = (4.0, 0.0)
    time.sleep(0.3)
    arrived(probe, resumed.goal_id)
    to_c = goals.wait(lambda g: g.goal.y_m == 3.0, after=n_goals)
    localizer.xy = (4.0, 3.0)
    time.sleep(0.3)
    arrived(probe, to_c.goal_id)
    done = states.wait(lambda s: s.tour_finished, after=n_states, timeout_s=5.0)
    assert done.tour_completed
    wait_for(lambda: saved(tmp_path) is None, what="progress file cleared")
    for t in tokens:
        t.undeclare()


def test_a_local_planner_gone_and_back_gets_the_goal_again(service, probe, localizer, tmp_path):
    tokens = [token(probe, n) for n in ("map", "global_planner")]
    planner = token(probe, "local_planner")
    nav = FakeNav(probe, [("far", 6.0, 0.0, "", 0, 0)])
    states = probe.collect("brain/state", brain_pb2.BrainState)
    goals = probe.collect("local_planner/goal", nav_pb2.NavGoal)
    incidents = probe.collect("incidents", common_pb2.Incident)
    service("guia-timer")
    service("guia-brain", *brain_args(tmp_path))
    wait_for(lambda: states.messages and "local_planner" not in states.messages[-1].missing_services,
             what="alive/local_planner seen")  # fmt: skip
    time.sleep(0.3)
    command(probe, 1, start_guide=brain_pb2.StartGuide())
    first = goals.wait()
    localizer.xy = (1.0, 0.0)
    time.sleep(0.3)

    planner.undeclare()
    gone = incidents.wait(lambda i: i.kind == "service_gone")
    assert "local_planner is gone" in gone.detail and gone.source == "brain"
    assert gone.error.code == 460
    states.wait(lambda s: "local_planner" in s.missing_services)
    time.sleep(0.3)
    assert len(goals) == 1  # nothing sent to nobody
    n, plans = len(goals), len(nav.plans)
    planner = token(probe, "local_planner")
    again = goals.wait(after=n)
    assert (again.goal.x_m, again.goal.y_m) == (6.0, 0.0) and again.goal_id != first.goal_id
    assert len(again.path.waypoints) == 2 and len(nav.plans) == plans + 1  # re-planned
    assert (nav.plans[-1].start.x_m, nav.plans[-1].start.y_m) == (1.0, 0.0)  # from where it is
    assert incidents.wait(lambda i: i.kind == "service_back").detail.startswith("local_planner")
    states.wait(
        lambda s: "local_planner" not in s.missing_services and s.state == "navigate_with_map"
    )
    for t in [*tokens, planner]:
        t.undeclare()


@pytest.mark.parametrize(
    ("content", "why"),
    [
        ('{"format": 1, "kind": "tour", "goa', "corrupt, not JSON"),
        ('{"format": 1, "kind": "tour"}', "corrupt (goals: missing)"),
    ],
    ids=["not-json", "fields-missing"],
)
def test_a_corrupt_progress_file_is_ignored_and_the_brain_starts_idle(
    service, probe, tmp_path, content, why
):
    tokens = [token(probe, n) for n in ("map", "global_planner", "local_planner")]
    FakeNav(probe, GOALS)
    (tmp_path / "progress.json").write_text(content)
    states = probe.collect("brain/state", brain_pb2.BrainState)
    goals = probe.collect("local_planner/goal", nav_pb2.NavGoal)
    preempts = probe.collect("brain/preempt", nav_pb2.Preempt)
    brain = service("guia-brain", *brain_args(tmp_path), wait_alive=True)
    preempts.wait()  # at start all the same: an old goal must not drive an idle brain
    state = states.wait(lambda s: "saved progress ignored" in s.detail)
    assert state.state == "idle" and state.tour_id == "" and not state.goals
    wait_for(lambda: "progress file ignored" in brain.log_text(), what="log line")
    line = next(ln for ln in brain.log_text().splitlines() if "progress file ignored" in ln)
    assert why in line and "starting idle" in line, line
    time.sleep(0.5)
    assert not goals.messages and brain.running
    assert not (tmp_path / "progress.json").exists()  # gone (a non-JSON one kept aside)
    assert (tmp_path / "progress.json.corrupt").exists() == (why == "corrupt, not JSON")
    for t in tokens:
        t.undeclare()


def test_a_timer_killed_with_the_leave_alarm_in_flight_does_not_wedge_the_tour(
    service, probe, localizer, tmp_path
):
    tokens = [token(probe, n) for n in ("map", "global_planner", "local_planner")]
    FakeNav(probe, [("a", 2.0, 0.0, "sa", 0.0, 1.0), ("b", 4.0, 0.0, "", 0.0, 0.0)])
    goals = probe.collect("local_planner/goal", nav_pb2.NavGoal)
    plays = probe.collect("sound/play", sound_pb2.SoundRequest)
    timer = service("guia-timer")
    service("guia-brain", *brain_args(tmp_path, "--alarm-grace-s=1.0"))
    time.sleep(0.3)
    command(probe, 1, start_guide=brain_pb2.StartGuide())
    to_a = goals.wait()
    localizer.xy = (2.0, 0.0)
    time.sleep(0.3)
    arrived(probe, to_a.goal_id)
    play = plays.wait(lambda p: p.sound_id == "sa")
    probe.publish(
        "sound/duration", sound_pb2.SoundDuration(request_id=play.request_id, duration_s=1.0)
    )
    t_duration = time.monotonic()
    time.sleep(0.3)  # the leave alarm (sync 1.0 + leave 1.0) asked of the timer ...
    timer.signal(signal.SIGKILL)  # ... which dies with it, and stays dead
    to_b = goals.wait(lambda g: g.goal.x_m == 4.0, timeout_s=8.0)
    waited = time.monotonic() - t_duration
    assert 2.0 <= waited < 2.0 + 1.0 + 1.5, waited  # due + grace + a tick and the mesh
    assert to_b.goal_id != to_a.goal_id
    for t in tokens:
        t.undeclare()

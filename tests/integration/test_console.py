"""The remote console: its TUI driven headless by Textual's pilot, and its scripting
mode as a subprocess. First the probe plays the brain (acks, state); then the
real guia-brain runs and the probe plays the base and the map."""

from __future__ import annotations

import asyncio
import json
import math
import subprocess
import sys
import threading
import time

import pytest
from guia.base.v1 import base_pb2
from guia.brain.v1 import brain_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia_console.tui import ConsoleApp
from guia_launcher.main import open_router
from guia_mesh import EVENT, STREAM, MeshOptions
from guia_testing.fixtures import copy_fixture, fixture
from guia_testing.mesh import free_port
from guia_testing.messages import localized
from guia_testing.paths import REPO
from textual.widgets import RichLog, Static


class ProbeBrain:
    """The brain's console side on the probe: acks every command, refuses teleop outside
    user mode, publishes the state after each mode change."""

    def __init__(self, probe):
        self.probe = probe
        self.commands: list[brain_pb2.Command] = []
        self.mode = brain_pb2.MODE_AUTOMATIC
        self.lock = threading.Lock()
        self.ack_pub = probe.node.publisher("brain/command_ack", brain_pb2.CommandAck, EVENT)
        self.state_pub = probe.node.publisher("brain/state", brain_pb2.BrainState, EVENT)
        probe.node.subscribe("brain/command", brain_pb2.Command, self.on_command)
        self.token = probe.node.session.liveliness().declare_token(probe.node.key("alive/brain"))

    def on_command(self, cmd):
        with self.lock:
            self.commands.append(cmd)
        which = cmd.WhichOneof("command")
        ack = brain_pb2.CommandAck(console_id=cmd.console_id, seq=cmd.seq, accepted=True)
        if which == "set_mode":
            self.mode = cmd.set_mode.mode
        elif which == "teleop" and self.mode != brain_pb2.MODE_USER:
            ack.accepted, ack.reason = False, "not in user mode"
        self.ack_pub.put(ack)
        if which in ("set_mode", "start_guide"):
            self.publish_state("guide" if which == "start_guide" else "idle")

    def publish_state(self, state, goal=""):
        self.state_pub.put(brain_pb2.BrainState(state=state, mode=self.mode, current_goal_id=goal,
                                                goal_count=3 if goal else 0))  # fmt: skip

    def of_kind(self, which):
        with self.lock:
            return [c for c in self.commands if c.WhichOneof("command") == which]


def wait_for(predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"{what} within {timeout_s} s"
        time.sleep(0.02)


async def until(pilot, predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"{what} within {timeout_s} s"
        await pilot.pause(0.05)


def near(app, x_m, y_m, within_m) -> bool:
    """The console shows a pose within `within_m` of (x_m, y_m)."""
    pose = app.client.status.to_dict()["pose"] if app.client is not None else None
    return pose is not None and math.hypot(pose["x_m"] - x_m, pose["y_m"] - y_m) < within_m


def status_text(app) -> str:
    return str(app.query_one("#status", Static).render())


def log_text(app, which="#log") -> str:
    return "\n".join(line.text for line in app.query_one(which, RichLog).lines)


KEY_NAMES = {" ": "space", ".": "full_stop", "-": "minus"}


def keys(text):
    """Key names that type `text`."""
    return [KEY_NAMES.get(ch, ch) for ch in text]


def run_app(app, scenario, size=(120, 36)):
    async def go():
        async with app.run_test(size=size) as pilot:
            await scenario(pilot)

    asyncio.run(go())


def test_tui_shows_live_state_and_commands_are_acked(mesh, probe):
    brain = ProbeBrain(probe)
    app = ConsoleApp(mesh.options(), console_id="tui-1")

    async def scenario(pilot):
        await until(pilot, lambda: app.client is not None and app.client.commands_matched(), 10,
                    "the console joins the mesh")  # fmt: skip
        # The pose is the localizer's; the odometry it belongs to is elsewhere (drift).
        probe.publish("localizer/pose", localized(1.25, 2.5, 1.5708, odom=(0.9, 2.4, 1.6)),
                      qos=STREAM)  # fmt: skip
        probe.publish(
            "localizer/state",
            localizer_pb2.LocalizerState(mode=localizer_pb2.LOCALIZER_MODE_TRACKING,
                                         reason="converged", particles=420, match=0.87),
        )  # fmt: skip
        probe.publish("base/battery", base_pb2.Battery(fraction=0.42, voltage_v=11.8), qos=STREAM)
        probe.publish("incidents", common_pb2.Incident(kind="blocked", detail="visitor ahead",
                      source="local_planner", severity=common_pb2.SEVERITY_WARNING))  # fmt: skip
        brain.publish_state("navigate_with_map", goal="Vitrina1")
        await until(pilot, lambda: "x 1.25 m" in status_text(app), 5, "the pose shown")
        await until(pilot, lambda: "Vitrina1" in status_text(app), 5, "the goal shown")
        text = status_text(app)
        assert "heading 90°" in text and "42 %" in text and "navigate_with_map" in text
        await until(pilot, lambda: "match 0.87" in status_text(app), 5, "the localizer shown")
        assert "tracking · match 0.87 · 420 particles · converged" in status_text(app)
        await until(pilot, lambda: "visitor ahead" in log_text(app, "#incidents"), 5,
                    "the incident listed")  # fmt: skip
        # Modes and guide from single keys; every command is acked.
        await pilot.press("u")
        await until(pilot, lambda: "✓ mode user" in log_text(app), 5, "user mode acked")
        await pilot.press("g")
        await until(pilot, lambda: "✓ guide" in log_text(app), 5, "guide acked")
        # Initial pose from the command line: `o` opens it with "pose ".
        await pilot.press("o", *keys("1.5 2 45"), "enter")
        await until(pilot, lambda: "✓ pose 1.50 2.00 45°" in log_text(app), 5, "pose acked")
        # Global localization from its key.
        await pilot.press("r")
        await until(pilot, lambda: "✓ relocalize" in log_text(app), 5, "relocalize acked")
        # A bad command is named, nothing is sent.
        sent = len(brain.commands)
        await pilot.press("colon", *keys("fly 3"), "enter")
        await until(pilot, lambda: "unknown command 'fly'" in log_text(app), 5, "error shown")
        assert len(brain.commands) == sent

    run_app(app, scenario)
    assert [c.set_mode.mode for c in brain.of_kind("set_mode")] == [brain_pb2.MODE_USER]
    pose = brain.of_kind("set_pose")[0].set_pose.pose
    assert (pose.x_m, pose.y_m, round(pose.yaw_rad, 4)) == (1.5, 2.0, 0.7854)
    assert len(brain.of_kind("relocalize")) == 1
    seqs = [c.seq for c in brain.commands if c.WhichOneof("command") != "teleop"]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    assert all(c.console_id == "tui-1" for c in brain.commands)


def test_held_key_keeps_moving_and_release_stops(mesh, probe):
    brain = ProbeBrain(probe)
    brain.mode = brain_pb2.MODE_USER
    app = ConsoleApp(mesh.options(), console_id="tui-teleop", release_s=0.4, resend_s=0.15)
    moves: list[tuple[float, int]] = []

    async def scenario(pilot):
        await until(pilot, lambda: app.client is not None and app.client.commands_matched(), 10,
                    "the console joins the mesh")  # fmt: skip
        start = time.monotonic()
        # A held key: the terminal repeats it every 30 ms for 1.2 s.
        while time.monotonic() - start < 1.2:
            await pilot.press("w")
            await pilot.pause(0.03)
        released = time.monotonic()
        await until(pilot, lambda: any(c.teleop.move == base_pb2.TELEOP_MOVE_STOP
                                       for c in brain.of_kind("teleop")), 3, "a stop")  # fmt: skip
        moves.append((time.monotonic() - released, 0))
        # The other moves, one tap each.
        for key in "xqezcad":
            await pilot.press(key)
            await pilot.pause(0.05)
        await pilot.press("space")
        await pilot.pause(0.3)

    run_app(app, scenario)
    teleop = brain.of_kind("teleop")
    forward = [c for c in teleop if c.teleop.move == base_pb2.TELEOP_MOVE_FORWARD]
    # 1.2 s held, resent every 0.15 s: a steady stream, not one per key repeat (40); what
    # keeps the base moving is the gap (below), a loaded machine may drop a resend or two.
    assert 4 <= len(forward) <= 12, len(forward)
    gaps = [b.stamp_s - a.stamp_s for a, b in zip(forward, forward[1:], strict=False)]
    assert max(gaps) < 0.5, gaps  # under the base's teleop_timeout_s
    first_stop = next(i for i, c in enumerate(teleop) if c.teleop.move == base_pb2.TELEOP_MOVE_STOP)
    assert all(c.teleop.move == base_pb2.TELEOP_MOVE_FORWARD for c in teleop[:first_stop])
    assert moves[0][0] < 1.0  # the stop came about release_s after the last repeat
    later = [c.teleop.move for c in teleop[first_stop + 1 :]]
    # Each tap sends its move at once (and maybe a resend while held); in order. On a
    # loaded machine two taps may come more than release_s apart, and the release's
    # stop between them is right: the moves are judged without those stops.
    stop = base_pb2.TELEOP_MOVE_STOP
    moved = [m for m in later if m != stop]
    distinct = [m for i, m in enumerate(moved) if i == 0 or m != moved[i - 1]]
    assert distinct == [
        base_pb2.TELEOP_MOVE_BACK, base_pb2.TELEOP_MOVE_FORWARD_LEFT,
        base_pb2.TELEOP_MOVE_FORWARD_RIGHT, base_pb2.TELEOP_MOVE_BACK_LEFT,
        base_pb2.TELEOP_MOVE_BACK_RIGHT, base_pb2.TELEOP_MOVE_SPIN_LEFT,
        base_pb2.TELEOP_MOVE_SPIN_RIGHT,
    ]  # fmt: skip
    assert later[-1] == stop  # space: stop, last


def test_quitting_while_a_key_is_held_stops_the_robot(mesh, probe):
    brain = ProbeBrain(probe)
    brain.mode = brain_pb2.MODE_USER
    app = ConsoleApp(mesh.options(), console_id="tui-quit", release_s=5.0)

    async def scenario(pilot):
        await until(pilot, lambda: app.client is not None and app.client.commands_matched(), 10,
                    "the console joins the mesh")  # fmt: skip
        await pilot.press("d")
        await until(pilot, lambda: brain.of_kind("teleop"), 5, "the move sent")
        await pilot.press("ctrl+q")  # long before release_s

    run_app(app, scenario)
    wait_for(lambda: brain.of_kind("teleop")[-1].teleop.move == base_pb2.TELEOP_MOVE_STOP, 5,
             "a stop on quit")  # fmt: skip
    assert brain.of_kind("teleop")[0].teleop.move == base_pb2.TELEOP_MOVE_SPIN_RIGHT


def test_teleop_refused_outside_user_mode_is_shown(mesh, probe):
    ProbeBrain(probe)
    app = ConsoleApp(mesh.options(), console_id="tui-refused")

    async def scenario(pilot):
        await until(pilot, lambda: app.client is not None and app.client.commands_matched(), 10,
                    "the console joins the mesh")  # fmt: skip
        await pilot.press("w")
        await until(pilot, lambda: "refused" in log_text(app), 5, "the refusal shown")
        assert "not in user mode" in log_text(app)

    run_app(app, scenario)


def console(mesh_flags, *args, timeout_s=30):
    return subprocess.run(
        [sys.executable, "-m", "guia_console.main", *mesh_flags, *args],
        capture_output=True, text=True, timeout=timeout_s, cwd=REPO,
    )  # fmt: skip


def test_scripting_send_and_status_json_see_what_the_tui_sees(mesh, probe):
    brain = ProbeBrain(probe)
    flags = mesh.args()
    done = console(flags, "send", "guide")
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "guide: accepted"
    assert len(brain.of_kind("start_guide")) == 1
    refused = console(flags, "send", "teleop", "forward")
    assert refused.returncode == 1 and "refused: not in user mode" in refused.stdout
    bad = console(flags, "send", "pose", "x", "1")
    assert bad.returncode == 64 and "X must be a number, got 'x'" in bad.stderr
    relocalize = console(flags, "relocalize")
    assert relocalize.returncode == 0, relocalize.stderr
    assert relocalize.stdout.strip() == "relocalize: accepted"
    assert len(brain.of_kind("relocalize")) == 1

    # Two consoles at once (the TUI and `status --json`) see the same live state.
    app = ConsoleApp(mesh.options(), console_id="tui-2")
    stop = threading.Event()

    def publish_pose():
        while not stop.is_set():
            probe.publish("localizer/pose", localized(3.5, 1.0, odom=(3.0, 1.0, 0.0)), qos=STREAM)
            probe.publish("base/battery", base_pb2.Battery(fraction=0.9), qos=STREAM)
            stop.wait(0.1)

    pub = threading.Thread(target=publish_pose, daemon=True)
    result: dict = {}

    async def scenario(pilot):
        await until(pilot, lambda: app.client is not None, 10, "the TUI joins")
        pub.start()
        await until(pilot, lambda: "x 3.50 m" in status_text(app), 5, "the TUI shows the pose")
        proc = await asyncio.to_thread(console, flags, "status", "--json", "--wait-s=1.0")
        result["status"] = proc

    try:
        run_app(app, scenario)
    finally:
        stop.set()
    proc = result["status"]
    assert proc.returncode == 0, proc.stderr
    snap = json.loads(proc.stdout)
    assert snap["pose"]["x_m"] == 3.5 and snap["battery"]["fraction"] == 0.9
    assert snap["pose"]["mode"] == "tracking"
    assert snap["alive"] == ["brain"]


def test_send_without_a_brain_fails_clearly(mesh):
    proc = console(mesh.args(), "--timeout-s=1", "send", "--ack-timeout-s=0.5", "user")
    assert proc.returncode == 2
    assert "no ack from the brain" in proc.stderr


def test_send_without_a_robot_fails_clearly():
    port = free_port()
    proc = console(["--connect", f"tcp/127.0.0.1:{port}", "--timeout-s=1"], "send", "user")
    assert proc.returncode == 2
    assert f"cannot reach the robot at tcp/127.0.0.1:{port}" in proc.stderr


def test_console_connects_late_and_reconnects_after_the_link_drops():
    """Client mode over a router that is not there yet, then goes away and comes back."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    robot_id = f"t{time.monotonic_ns() % 10**9}"
    options = MeshOptions(mode="client", connect=[endpoint], no_multicast_scouting=True,
                          cfg=["transport/link/tx/lease:1000"], robot_id=robot_id)  # fmt: skip
    robot_options = MeshOptions(mode="peer", connect=[endpoint], listen=["tcp/127.0.0.1:0"],
                                no_multicast_scouting=True, cfg=["transport/link/tx/lease:1000"],
                                robot_id=robot_id)  # fmt: skip
    app = ConsoleApp(options, console_id="tui-late")
    holder: dict = {}

    def start_robot(x):
        from guia_mesh import Node

        holder["router"] = open_router(endpoint, lease_ms=1000)
        node = Node("localizer", robot_options)
        holder["node"] = node
        pub = node.publisher("localizer/pose", localizer_pb2.LocalizedPose, STREAM)
        stop = threading.Event()
        holder["stop"] = stop

        def loop():
            while not stop.wait(0.1):
                pub.put(localized(x, 0.5))

        threading.Thread(target=loop, daemon=True).start()

    def stop_robot():
        holder["stop"].set()
        holder["node"].close()
        holder["router"].close()

    async def scenario(pilot):
        await pilot.pause(1.5)
        assert app.client is None and "connecting to" in status_text(app)
        start_robot(1.0)
        await until(pilot, lambda: "x 1.00 m" in status_text(app), 15, "connected late")
        stop_robot()
        await until(pilot, lambda: "disconnected" in status_text(app), 10, "the loss shown")
        start_robot(2.0)
        await until(pilot, lambda: "x 2.00 m" in status_text(app), 15, "reconnected")
        assert "disconnected" not in status_text(app)

    try:
        run_app(app, scenario)
    finally:
        if "stop" in holder:
            stop_robot()


@pytest.fixture
def real_brain(service, probe):
    """The real guia-brain (with the real timer); the probe is the base."""
    service("guia-timer")
    return service("guia-brain")


def test_tui_against_the_real_brain_user_mode_and_teleop(real_brain, mesh, probe):
    teleop = probe.collect("base/teleop", base_pb2.TeleopCommand)
    states = probe.collect("brain/state", brain_pb2.BrainState)
    probe.publish("localizer/pose", localized(1.0, 1.0), qos=STREAM)
    app = ConsoleApp(mesh.options(), console_id="tui-real")

    async def scenario(pilot):
        await until(pilot, lambda: app.client is not None and app.client.commands_matched(), 10,
                    "the console joins the mesh")  # fmt: skip
        await pilot.press("u")
        await until(pilot, lambda: "✓ mode user" in log_text(app), 5, "the brain acks user")
        await until(pilot, lambda: "(user)" in status_text(app), 5, "the brain reports user mode")
        for _ in range(10):
            await pilot.press("a")
            await pilot.pause(0.03)
        await asyncio.to_thread(teleop.wait, lambda m: m.move == base_pb2.TELEOP_MOVE_STOP, 5.0)

    run_app(app, scenario)
    moves = [m.move for m in teleop.messages]
    assert base_pb2.TELEOP_MOVE_SPIN_LEFT in moves, moves
    assert moves[-1] == base_pb2.TELEOP_MOVE_STOP
    assert any(s.mode == brain_pb2.MODE_USER for s in states.messages)


def test_teleop_drives_the_simulated_robot_and_the_viewer_records_it(service, probe, mesh,
                                                                     tmp_path):  # fmt: skip
    """Real simulator, map, localizer (odometry method), timer, brain and viewer: the TUI's
    keys move the robot, the viewer records it, and the recording holds the motion."""
    from guia_viewer.recording import entity_rows

    room = fixture("maps/room.xml")
    rrd = tmp_path / "teleop.rrd"
    service("guia-sim", f"--map={room}", "--start-x-m=1.0", "--start-y-m=2.0",
            "--start-yaw-rad=0.0", "--teleop-timeout-s=0.5", "--visitors=0")  # fmt: skip
    service("guia-map", f"--map={room}")
    service("guia-localizer", "--method=odometry", "--initial-pose=1.0,2.0,0.0", clock="sim")
    service("guia-timer", clock="sim")
    service("guia-brain", clock="sim")
    service("guia-viewer", f"--record={rrd}", "--pose-rate-hz=0", clock="sim")
    poses = probe.collect("localizer/pose", localizer_pb2.LocalizedPose)
    app = ConsoleApp(mesh.options(), console_id="tui-sim")

    async def scenario(pilot):
        await until(pilot, lambda: app.client is not None and app.client.commands_matched(), 10,
                    "the console joins the mesh")  # fmt: skip
        await until(pilot, lambda: "x 1.00 m" in status_text(app), 10, "the sim's pose shown")
        # The operator's initial pose (seed Fig 42): 2.0, 1.5 facing +y.
        await pilot.press("o", *keys("2 1.5 90"), "enter")
        await until(pilot, lambda: "x 2.00 m  y 1.50 m  heading 90°" in status_text(app), 10,
                    "the set pose reported back by the localizer")  # fmt: skip
        await pilot.press("u")
        await until(pilot, lambda: "(user)" in status_text(app), 5, "user mode")
        start = time.monotonic()
        while time.monotonic() - start < 2.0:  # hold `w` for 2 s
            await pilot.press("w")
            await pilot.pause(0.03)
        released.append(time.monotonic())
        await pilot.pause(1.5)  # released: the console stops it

    released: list[float] = []
    run_app(app, scenario)
    after_set = [p.pose for p in poses.messages if abs(p.pose.x_m - 2.0) < 0.05]
    assert after_set, "the localizer never reported the set pose"
    ys = [p.y_m for p in after_set]
    assert max(ys) > 1.9, f"the robot did not move forward (+y): max y {max(ys):.2f}"
    # Stopped after the release: from 1 s on (the console's release, the base's teleop
    # timeout and its braking) the poses barely move; a still base sends few.
    late = released[0] + 1.0
    settled = [m.pose for m, t in zip(poses.messages, poses.stamps, strict=True) if t >= late]
    tail = settled or [poses.messages[-1].pose]
    assert max(p.y_m for p in tail) - min(p.y_m for p in tail) < 0.01, tail
    time.sleep(0.5)
    rows = entity_rows(rrd)
    assert rows["world/map/robot/body"] >= 20
    assert rows["world/map/sensors/range"] >= 5
    assert rows["status/brain"] >= 1


def test_a_console_that_joins_late_sees_the_brain_state(real_brain, mesh, probe):
    first = ConsoleApp(mesh.options(), console_id="tui-first")

    async def switch_to_user(pilot):
        await until(pilot, lambda: first.client is not None and first.client.commands_matched(),
                    10, "the first console joins")  # fmt: skip
        await pilot.press("u")
        await until(pilot, lambda: "(user)" in status_text(first), 5, "user mode")

    run_app(first, switch_to_user)
    late = ConsoleApp(mesh.options(), console_id="tui-late-joiner")

    async def look(pilot):
        await until(pilot, lambda: late.client is not None, 10, "the late console joins")
        await until(pilot, lambda: "(user)" in status_text(late), 3, "the brain state shown")

    run_app(late, look)


def test_console_starts_a_guide_on_the_launched_sim_and_the_robot_goes_on_without_it(tmp_path):
    """deploy/sim.toml through the real launcher (every service, the viewer recording), on
    a room map: the TUI sets the pose and starts the guide, quits; the robot keeps going."""
    import os
    import signal as sig

    from guia_testing.paths import VENV_BIN

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    robot_id = f"t{os.getpid()}{time.monotonic_ns() % 10**6}"
    copy_fixture("maps/room.xml", tmp_path / "room.xml")
    copy_fixture("maps/room_tour.xml", tmp_path / "tour.xml")
    zenoh = tmp_path / "zenoh.json5"
    zenoh.write_text(json.dumps({
        "mode": "peer", "connect": {"endpoints": [endpoint]},
        "listen": {"endpoints": ["tcp/127.0.0.1:0"]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tx": {"lease": 1000}}},
    }))  # fmt: skip
    rrd = tmp_path / "launched.rrd"
    manifest = tmp_path / "sim.toml"
    manifest.write_text(f"""extends = "{REPO / "deploy" / "sim.toml"}"
robot_id = "{robot_id}"
[hosts.robot]
zenoh = "{zenoh}"
router = "{endpoint}"
[services.map.params]
map = "{tmp_path / "room.xml"}"
tour = "{tmp_path / "tour.xml"}"
[services.base.params]
map = "{tmp_path / "room.xml"}"
start_x_m = 1.0
start_y_m = 2.0
[services.sound.params]
sounds = "{REPO / "maps" / "planta3" / "sounds.xml"}"
output = "null"
[services.viewer.params]
record = "{rrd}"
""")
    log = open(tmp_path / "launcher.log", "wb")
    launcher = subprocess.Popen(
        [str(VENV_BIN / "guia-launch"), str(manifest), "--log-dir", str(tmp_path / "logs")],
        stdout=log, stderr=subprocess.STDOUT, cwd=REPO, start_new_session=True,
    )  # fmt: skip
    options = MeshOptions(mode="client", connect=[endpoint], no_multicast_scouting=True,
                          cfg=["transport/link/tx/lease:1000"], robot_id=robot_id)  # fmt: skip
    app = ConsoleApp(options, console_id="tui-launched")
    seen: dict = {}

    async def scenario(pilot):
        # The localizer's estimate of the sim's start (1, 2): within a few centimetres.
        await until(pilot, lambda: near(app, 1.0, 2.0, 0.1), 60, "the localized pose")
        # The viewer too: events (the global path, the brain state) are not replayed to
        # a subscriber that joins after them.
        await until(pilot, lambda: {"brain", "viewer"} <= set(
            status_text(app).split("alive")[-1].replace(",", " ").split()), 30,
            "the brain and the viewer alive")  # fmt: skip
        await pilot.press("o", *keys("1 2 0"), "enter")
        await until(pilot, lambda: "✓ pose" in log_text(app), 10, "the pose acked")
        await pilot.press("g")
        await until(pilot, lambda: "✓ guide" in log_text(app), 10, "the guide acked")
        await until(pilot, lambda: "recorrido_sala" in status_text(app), 20, "the tour shown")
        seen["state"] = status_text(app)

    try:
        run_app(app, scenario)
        # The console is gone; the robot goes on with its tour.
        first = console(["--connect", endpoint, "--robot-id", robot_id], "status", "--json",
                        "--wait-s=1.0")  # fmt: skip
        time.sleep(3.0)
        later = console(["--connect", endpoint, "--robot-id", robot_id], "status", "--json",
                        "--wait-s=1.0")  # fmt: skip
    finally:
        os.killpg(launcher.pid, sig.SIGTERM)
        launcher.wait(30)
        log.close()
    launcher_log = (tmp_path / "launcher.log").read_text(errors="replace")
    assert "Vitrina1" in seen["state"], seen["state"]
    a, b = json.loads(first.stdout)["pose"], json.loads(later.stdout)["pose"]
    moved = math.hypot(b["x_m"] - a["x_m"], b["y_m"] - a["y_m"])
    assert moved > 0.3, (
        f"the robot stopped without the console: moved {moved:.2f} m\n{launcher_log[-3000:]}"
    )
    from guia_viewer.recording import entity_rows

    rows = entity_rows(rrd)
    assert rows["world/map/paths/global"] >= 1 and rows["world/map/obstacles"] >= 1, rows


def test_volume_reaches_the_sound_service(service, mesh, probe, tmp_path):
    """`guia-console volume` publishes sound/volume; the real sound service takes it
    (a level out of 0..1 comes back as its bad_volume incident, a good one does not)."""
    from guia.common.v1 import common_pb2

    sounds = tmp_path / "sounds.xml"
    sounds.write_text('<?xml version="1.0"?>\n<sonidos/>\n', encoding="utf-8")
    service("guia-sound", f"--sounds={sounds}", "--output=null")
    incidents = probe.collect("incidents", common_pb2.Incident)
    ok = console(mesh.args(), "volume", "0.4")
    assert ok.returncode == 0, ok.stderr
    assert ok.stdout.strip() == "volume 0.4: sent"
    bad = console(mesh.args(), "volume", "7")
    assert bad.returncode == 0, bad.stderr
    incidents.wait(lambda i: i.kind == "bad_volume", timeout_s=5)
    time.sleep(0.5)
    assert [i.kind for i in incidents.messages].count("bad_volume") == 1


def test_volume_without_a_sound_service_fails_clearly(mesh):
    done = console(mesh.args(), "--timeout-s=1", "volume", "0.5")
    assert done.returncode == 2 and "no sound service listens" in done.stderr

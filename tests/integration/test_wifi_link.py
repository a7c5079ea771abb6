"""The wifi link between robot and laptop, across two network namespaces.

A robot host and a laptop host, each a network namespace made here, joined by
a veth pair whose addresses (10.77.0.1, 10.77.0.2) exist only inside them.
The robot runs `guia-launch --host robot` on a manifest extending
deploy/robot.toml (the simulator as the base, a small room, wall clock): its
services on the namespace's loopback router, the TLS gateway on 10.77.0.1.
The laptop runs the real console (scripting mode, and the TUI driven by
Textual's pilot in a child process). A recorder on the robot's loopback
router sees what reaches the brain and the base.

Run: `.venv/bin/python -m pytest tests/integration/test_wifi_link.py -q` (root).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest
from guia_launcher import certs, wifi
from guia_testing.fixtures import copy_fixture
from guia_testing.paths import REPO

pytestmark = [pytest.mark.netns, pytest.mark.xdist_group("wifi_link"), pytest.mark.timeout(400)]

ROBOT_IP, LAPTOP_IP = "10.77.0.1", "10.77.0.2"
GATEWAY = f"tls/{ROBOT_IP}:7448"
PY = sys.executable
TELEOP_TIMEOUT_S = 0.5  # the base's own (deploy/sim.toml [services.base.params])
ROBOT_RADIUS_M = 0.19  # the simulator's (how far a turn moves the rim)
# The test manifest's rate limit for base/odom on the wifi (the simulator sends 10 Hz).
POSE_LIMIT_HZ = 4.0


def _why_not() -> str | None:
    if os.geteuid() != 0:
        return "needs root to create network namespaces (ip netns add)"
    if shutil.which("ip") is None:
        return "needs iproute2's `ip` (just system-deps)"
    return None


if (_reason := _why_not()) is not None:
    pytest.skip(_reason, allow_module_level=True)


# -- programs run inside the namespaces ------------------------------------------------------

# On the robot: everything that reaches the brain and the base, one JSON line per sample.
RECORDER = textwrap.dedent("""
    import json, sys, threading, time, zenoh
    from google.protobuf.json_format import MessageToDict
    from guia.base.v1 import base_pb2
    from guia.brain.v1 import brain_pb2
    from guia.common.v1 import common_pb2
    KEYS = {"brain/command": brain_pb2.Command, "brain/command_ack": brain_pb2.CommandAck,
            "brain/state": brain_pb2.BrainState, "base/teleop": base_pb2.TeleopCommand,
            "base/velocity": base_pb2.VelocityCommand, "base/odom": common_pb2.Pose2D}
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", '["tcp/127.0.0.1:7447"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    out, lock = open(sys.argv[1], "a", buffering=1), threading.Lock()
    def on(key, kind):
        def cb(sample):
            msg = kind()
            msg.ParseFromString(sample.payload.to_bytes())
            line = json.dumps({"t": time.monotonic(), "key": key,
                               "msg": MessageToDict(msg, preserving_proto_field_name=True)})
            with lock:
                out.write(line + "\\n")
        return cb
    subs = [session.declare_subscriber("guia/guia/" + k, on(k, v)) for k, v in KEYS.items()]
    print("recording", flush=True)
    sys.stdin.read()
    session.close()
""")

# On the robot: who answers the map's tour query, who is alive (a fake service must not be).
ROBOT_ASK = textwrap.dedent("""
    import json, zenoh
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", '["tcp/127.0.0.1:7447"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    try:
        replies = list(session.get("guia/guia/map/tour", timeout=2.0,
                                   consolidation=zenoh.ConsolidationMode.NONE))
        evil = sum(1 for r in replies if r.ok and r.ok.payload.to_bytes() == b"evil")
        alive = [str(r.ok.key_expr) for r in session.liveliness().get("guia/guia/alive/*", timeout=1.0)
                 if r.ok]
        print(json.dumps({"tour_replies": len(replies), "evil_replies": evil, "alive": alive}))
    finally:
        session.close()
""")

# On the laptop: the console's TUI under Textual's pilot; prints what it shows every 0.1 s
# and takes `press KEY...`, `hold KEY SECONDS` and `quit` on stdin.
TUI = textwrap.dedent("""
    import asyncio, json, queue, sys, threading, time
    from guia_console.main import build_parser, mesh_options
    from guia_console.tui import ConsoleApp
    from textual.widgets import RichLog, Static
    args = build_parser().parse_args(sys.argv[1:])
    app = ConsoleApp(mesh_options(args), console_id="wifi-tui")
    inbox = queue.Queue()
    threading.Thread(target=lambda: [inbox.put(l.split()) for l in sys.stdin], daemon=True).start()
    async def drive(pilot):
        hold, until = None, 0.0
        while True:
            while not inbox.empty():
                words = inbox.get()
                if words[0] == "quit":
                    return
                if words[0] == "press":
                    await pilot.press(*words[1:])
                if words[0] == "hold":
                    hold, until = words[1], time.monotonic() + float(words[2])
            if hold and time.monotonic() < until:
                await pilot.press(hold)
            snap = app.client.status.to_dict(time.monotonic()) if app.client else None
            log = "\\n".join(line.text for line in app.query_one("#log", RichLog).lines)
            print(json.dumps({"t": time.monotonic(), "status": str(app.query_one("#status", Static).render()),
                              "snap": snap, "log": log[-3000:]}), flush=True)
            await pilot.pause(0.1)
    async def main():
        async with app.run_test(size=(160, 48)) as pilot:
            await drive(pilot)
    asyncio.run(main())
""")

# On the laptop: a hostile client with a real login, putting straight on keys its role
# may not write; then it counts what it receives for a while.
HOSTILE = textwrap.dedent("""
    import json, sys, time, zenoh
    from guia.base.v1 import base_pb2
    from guia.brain.v1 import brain_pb2
    from guia.map.v1 import map_pb2
    conf = zenoh.Config.from_file(sys.argv[1])
    conf.insert_json5("connect/endpoints", json.dumps([sys.argv[2]]))
    tag, listen_s, counts = sys.argv[3], float(sys.argv[4]), {}
    def count(sample):
        key = str(sample.key_expr).removeprefix("guia/guia/")
        counts[key] = counts.get(key, 0) + 1
    def run(session):
        for k in ("localizer/pose", "base/odom", "brain/state", "brain/command_ack", "incidents",
                  "sensors/range"):
            session.declare_subscriber("guia/guia/" + k, count)
        alive = [str(r.ok.key_expr) for r in session.liveliness().get("guia/guia/alive/*", timeout=1.0)
                 if r.ok]
        # Pretend to be a service: a liveliness token and the map's tour queryable.
        token = session.liveliness().declare_token("guia/guia/alive/fake-" + tag)
        fake_map = session.declare_queryable("guia/guia/map/tour", lambda q: q.reply(q.key_expr, b"evil"))
        request = map_pb2.ObstaclesRequest(include_local=True).SerializeToString()
        maps = [r for r in session.get("guia/guia/map/obstacles", payload=request, timeout=2.0) if r.ok]
        time.sleep(0.5)
        cmd = brain_pb2.Command(console_id=tag, seq=1)
        cmd.set_mode.mode = brain_pb2.MODE_USER
        teleop = base_pb2.TeleopCommand(move=base_pb2.TELEOP_MOVE_FORWARD, source=tag)
        velocity = base_pb2.VelocityCommand(linear_m_s=0.3, angular_rad_s=0.777)
        for _ in range(5):
            session.put("guia/guia/brain/command", cmd.SerializeToString())
            session.put("guia/guia/base/teleop", teleop.SerializeToString())
            session.put("guia/guia/base/velocity", velocity.SerializeToString())
            time.sleep(0.1)
        print("declared", flush=True)
        sys.stdin.readline()  # the test has asked the robot who answers and who is alive
        counts.clear()
        since = time.monotonic()
        time.sleep(listen_s)
        until = time.monotonic()
        print(json.dumps({"alive": alive, "counts": dict(counts), "map_replies": len(maps),
                          "since": since, "until": until}), flush=True)
    session = zenoh.open(conf)
    try:
        run(session)
    finally:
        session.close()  # explicitly: an open session hangs the interpreter's exit
""")
HOSTILE_TURN = 0.777  # the angular speed only the hostile client puts on base/velocity


# -- the two hosts -------------------------------------------------------------------------


def ip(*args: str) -> None:
    proc = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)
    if proc.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {proc.stderr.strip()}")


class Hosts:
    """Two namespaces and the veth between them; `cut()` / `restore()` the laptop's end."""

    def __init__(self) -> None:
        tag = f"{os.getpid() % 100000}"
        self.robot, self.laptop = f"guia-robot-{tag}", f"guia-laptop-{tag}"
        self.robot_if, self.laptop_if = f"gr{tag}", f"gl{tag}"

    def create(self) -> None:
        ip("netns", "add", self.robot)
        ip("netns", "add", self.laptop)
        ip("link", "add", self.robot_if, "type", "veth", "peer", "name", self.laptop_if)
        ip("link", "set", self.robot_if, "netns", self.robot)
        ip("link", "set", self.laptop_if, "netns", self.laptop)
        for ns, dev, addr in (
            (self.robot, self.robot_if, ROBOT_IP),
            (self.laptop, self.laptop_if, LAPTOP_IP),
        ):
            ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "link", "set", dev, "up")

    def destroy(self) -> None:
        # Deleting a namespace deletes its end of the veth, and the other end with it.
        for ns in (self.robot, self.laptop):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)
        subprocess.run(["ip", "link", "del", self.robot_if], capture_output=True, timeout=10)

    def cut(self) -> None:
        ip("-n", self.laptop, "link", "set", self.laptop_if, "down")

    def restore(self) -> None:
        ip("-n", self.laptop, "link", "set", self.laptop_if, "up")

    def cmd(self, ns: str, *argv: str) -> list[str]:
        return ["ip", "netns", "exec", ns, *argv]


class Recorder:
    """Reads the robot-side recorder's lines."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def samples(self, key: str, since: float = 0.0, until: float = math.inf) -> list[dict]:
        out = []
        for line in self.path.read_text().splitlines():
            item = json.loads(line)
            if item["key"] == key and since <= item["t"] <= until:
                out.append(item)
        return out

    def last_pose(self) -> dict:
        poses = self.samples("base/odom")
        assert poses, "the robot publishes no pose"
        return poses[-1]["msg"]


def wait_for(predicate, timeout_s: float, what: str, period_s: float = 0.05):
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        assert time.monotonic() < deadline, f"{what} within {timeout_s} s"
        time.sleep(period_s)


SOUNDS = REPO / "maps" / "sounds"
LONG_LEG_GOAL = "fondo"


def write_hall(tmp: Path) -> Path:
    hall = tmp / "hall"
    hall.mkdir()
    # A 10 m x 4 m hall: the tour starts where the robot stands, then a straight 7 m leg
    # (about 15 s, long enough to cut the link on it), then one more goal.
    copy_fixture("maps/pasillo.xml", hall / "map.xml")
    copy_fixture("maps/pasillo_tour.xml", hall / "tour.xml")
    ids = ("puerta", "vuelta", "paso_por_favor", "bateria_baja")
    files = {i: next(SOUNDS.glob(f"{i}.*")) for i in ids}
    lines = "".join(f'  <sonido id="{i}" ruta="{f}"/>\n' for i, f in files.items())
    (hall / "sounds.xml").write_text(f"<sonidos>\n{lines}</sonidos>\n")
    return hall


def write_manifest(tmp: Path, secrets: Path) -> Path:
    """deploy/robot.toml with the simulator for the PIC, the hall, the test's secrets."""
    hall = write_hall(tmp)
    manifest = tmp / "robot-test.toml"
    manifest.write_text(
        textwrap.dedent(f"""
        extends = "{REPO / "deploy" / "robot.toml"}"
        clock = "wall"
        [hosts.robot.wifi]
        listen = "{GATEWAY}"
        users = "{secrets / "users.txt"}"
        root_ca = "{secrets / "ca.pem"}"
        certificate = "{secrets / "robot.pem"}"
        private_key = "{secrets / "robot.key"}"
        [hosts.robot.rate_limits]
        "base/odom" = {POSE_LIMIT_HZ}
        [hosts.laptop.wifi]
        credentials = "{secrets / "operator.credentials"}"
        root_ca = "{secrets / "ca.pem"}"
        certificate = "{secrets / "operator.pem"}"
        private_key = "{secrets / "operator.key"}"
        [services.map.params]
        map = "{hall / "map.xml"}"
        tour = "{hall / "tour.xml"}"
        [services.brain.params]
        charger_x_m = 1.0
        charger_y_m = 1.0
        [services.sound.params]
        sounds = "{hall / "sounds.xml"}"
        output = "null"
        [services.base]
        impl = "simulator"
        [services.base.params]
        map = "{hall / "map.xml"}"
        start_x_m = 1.0
        start_y_m = 1.0
        charger_x_m = 1.0
        charger_y_m = 1.0
        teleop_timeout_s = {TELEOP_TIMEOUT_S}
        visitors = 0
        # A still world sends pose and scans on change and every idle_period_s: at
        # 0.1 s they stream at 10 Hz whether the robot moves or not (the thinning needs it).
        idle_period_s = 0.1
        seed = 1
    """)
    )
    return manifest


class Link:
    """The running robot, the laptop's configs, and how to run the console on the laptop."""

    def __init__(self, hosts: Hosts, tmp: Path, secrets: Path, rogue: Path, recorder: Recorder,
                 manifest: Path) -> None:  # fmt: skip
        self.hosts, self.tmp, self.secrets, self.rogue = hosts, tmp, secrets, rogue
        self.recorder, self.manifest = recorder, manifest

    def config(self, name: str, *, user: str = "operator", password_of: str | None = None,
               cert_dir: Path | None = None, ca_dir: Path | None = None, login: bool = True,
               client_cert: bool = True) -> Path:  # fmt: skip
        """A laptop Zenoh file: the operator's by default; the keywords make the wrong ones."""
        creds = self.secrets / f"{user}.credentials"
        if password_of is not None:
            _, password = certs.read_credentials(self.secrets / f"{password_of}.credentials")
            creds = self.tmp / f"{name}.credentials"
            creds.write_text(f"{user}:{password}\n")
        client = wifi.WifiClient(
            credentials=creds,
            root_ca=(ca_dir or self.secrets) / "ca.pem",
            certificate=(cert_dir or self.secrets) / f"{user}.pem",
            private_key=(cert_dir or self.secrets) / f"{user}.key",
        )
        conf = wifi.client_config(client, REPO / "deploy" / "zenoh" / "laptop.json5", "test")
        if not login:
            conf.insert_json5("transport/auth/usrpwd/user", "null")
            conf.insert_json5("transport/auth/usrpwd/password", "null")
        if not client_cert:
            conf.insert_json5("transport/link/tls/enable_mtls", "false")
            conf.insert_json5("transport/link/tls/connect_certificate", "null")
            conf.insert_json5("transport/link/tls/connect_private_key", "null")
        path = self.tmp / f"{name}.json5"
        path.write_text(str(conf))
        return path

    def console(self, config: Path, *words: str, console_id: str, timeout_s: float = 5.0):
        argv = [PY, "-m", "guia_console.main", "--config", str(config), "--connect", GATEWAY,
                "--console-id", console_id, f"--timeout-s={timeout_s}", *words]  # fmt: skip
        return subprocess.run(self.hosts.cmd(self.hosts.laptop, *argv), capture_output=True, text=True,
                              timeout=timeout_s + 20, cwd=REPO)  # fmt: skip

    def hostile(self, config: Path, tag: str, listen_s: float) -> dict:
        """Run HOSTILE on the laptop; while it listens, ask the robot who answers and who is alive."""
        argv = [PY, "-c", HOSTILE, str(config), GATEWAY, tag, str(listen_s)]
        proc = subprocess.Popen(self.hosts.cmd(self.hosts.laptop, *argv), stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)  # fmt: skip
        try:
            assert proc.stdout is not None
            first = proc.stdout.readline()
            assert first.strip() == "declared", first + (proc.stderr.read() if proc.stderr else "")
            ask = subprocess.run(self.hosts.cmd(self.hosts.robot, PY, "-c", ROBOT_ASK),
                                 capture_output=True, text=True, timeout=20, cwd=REPO)  # fmt: skip
            assert ask.returncode == 0, ask.stderr[-2000:]
            out, err = proc.communicate("go\n", timeout=listen_s + 20)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 0, err[-2000:]
        result = json.loads(out.strip().splitlines()[-1])
        result["robot_saw"] = json.loads(ask.stdout.strip().splitlines()[-1])
        return result

    def commands_from(self, console_id: str) -> list[dict]:
        return [
            s
            for s in self.recorder.samples("brain/command")
            if s["msg"].get("console_id") == console_id
        ]


@pytest.fixture(scope="module")
def link(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wifi")
    secrets, rogue = tmp / "secrets", tmp / "rogue"
    certs.generate(secrets, users=["operator", "screen"], robot_names=["guia-robot.local"],
                   robot_ips=[ROBOT_IP], echo=False)  # fmt: skip
    certs.generate(rogue, users=["operator"], robot_names=["guia-robot.local"], robot_ips=[ROBOT_IP],
                   echo=False)  # fmt: skip
    manifest = write_manifest(tmp, secrets)
    hosts = Hosts()
    try:
        hosts.create()
    except RuntimeError as exc:  # root without CAP_NET_ADMIN (a container): not this code's fault
        hosts.destroy()
        pytest.skip(f"cannot make the two network namespaces: {exc}")
    procs: list[subprocess.Popen] = []
    try:
        launcher_out = open(tmp / "launcher.out", "w")  # noqa: SIM115 - closed in the finally
        launcher = subprocess.Popen(
            hosts.cmd(hosts.robot, PY, "-m", "guia_launcher.main", str(manifest), "--host", "robot",
                      "--log-dir", str(tmp / "logs")),
            stdout=launcher_out, stderr=subprocess.STDOUT, cwd=REPO, start_new_session=True,
        )  # fmt: skip
        procs.append(launcher)
        out = tmp / "launcher.out"
        wanted = ["alive/brain up", "alive/map up", "alive/local_planner up", "alive/global_planner up",
                  "alive/timer up", "alive/sound up", "wifi gateway for host robot"]  # fmt: skip

        def launched() -> bool:
            assert launcher.poll() is None, (
                f"the robot's launcher exited:\n{out.read_text()[-3000:]}"
            )
            text = out.read_text()
            return all(w in text for w in wanted)

        wait_for(launched, 60, "the robot's services up (see launcher.out)", period_s=0.2)
        record = tmp / "robot-record.jsonl"
        record.touch()
        recorder_proc = subprocess.Popen(hosts.cmd(hosts.robot, PY, "-c", RECORDER, str(record)),
                                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=REPO)  # fmt: skip
        procs.append(recorder_proc)
        assert recorder_proc.stdout is not None and "recording" in recorder_proc.stdout.readline()
        recorder = Recorder(record)
        wait_for(lambda: recorder.samples("base/odom"), 20, "the simulator's pose on the robot")
        yield Link(hosts, tmp, secrets, rogue, recorder, manifest)
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, 15) if proc is procs[0] else proc.terminate()
                    proc.wait(10)
                except (subprocess.TimeoutExpired, ProcessLookupError):
                    proc.kill()
        hosts.destroy()


# -- the tests ---------------------------------------------------------------------------------


def test_the_operator_console_drives_the_robot_across_the_link(link):
    op = link.config("operator")
    proc = link.console(op, "send", "user", console_id="op-1")
    assert proc.returncode == 0, proc.stderr
    assert "accepted" in proc.stdout
    start = link.recorder.last_pose()
    t_sent = time.monotonic()
    proc = link.console(op, "send", "teleop", "forward", console_id="op-1")
    assert proc.returncode == 0, proc.stderr
    teleop = wait_for(lambda: link.recorder.samples("base/teleop", since=t_sent), 5,
                      "the brain's teleop to the base")  # fmt: skip
    assert teleop[0]["msg"]["move"] == "TELEOP_MOVE_FORWARD"

    def moved() -> bool:
        now = link.recorder.last_pose()
        return math.hypot(now["x_m"] - start["x_m"], now.get("y_m", 0) - start.get("y_m", 0)) > 0.05

    wait_for(moved, 5, "the robot moved forward")
    time.sleep(1.0)  # the move lasts teleop_timeout_s; then back to about where it was
    proc = link.console(op, "send", "teleop", "back", console_id="op-1")
    assert proc.returncode == 0, proc.stderr
    proc = link.console(op, "send", "auto", console_id="op-1")
    assert proc.returncode == 0, proc.stderr
    proc = link.console(op, "status", "--json", console_id="op-1")
    assert proc.returncode == 0, proc.stderr
    snap = json.loads(proc.stdout)
    robot = link.recorder.last_pose()
    assert snap["pose"] is not None, "the operator sees the pose"
    assert (
        math.hypot(snap["pose"]["x_m"] - robot["x_m"], snap["pose"]["y_m"] - robot.get("y_m", 0))
        < 0.05
    )
    assert {"brain", "map", "simulator"} <= set(snap["alive"]), snap["alive"]
    assert len(link.commands_from("op-1")) == 4


def test_the_laptop_launcher_gives_its_services_and_the_console_their_login(link):
    """`guia-launch --host laptop`: the viewer joins over TLS; the console line it prints works."""
    laptop_zenoh = link.tmp / "laptop-here.json5"
    text = (REPO / "deploy" / "zenoh" / "laptop.json5").read_text()
    laptop_zenoh.write_text(text.replace("tls/guia-robot.local:7448", GATEWAY))
    manifest = link.tmp / "laptop-test.toml"
    manifest.write_text(f'extends = "{link.manifest}"\n[hosts.laptop]\nzenoh = "{laptop_zenoh}"\n')
    out = link.tmp / "laptop-launcher.out"
    with open(out, "w") as sink:
        launcher = subprocess.Popen(
            link.hosts.cmd(link.hosts.laptop, PY, "-m", "guia_launcher.main", str(manifest), "--host",
                           "laptop", "--log-dir", str(link.tmp / "laptop-logs")),
            stdout=sink, stderr=subprocess.STDOUT, cwd=REPO, start_new_session=True,
        )  # fmt: skip
    try:
        line = wait_for(lambda: [x for x in out.read_text().splitlines() if "console is run by hand" in x],
                        20, "the launcher's console line")[0]  # fmt: skip
        written = link.secrets / "zenoh-laptop.json5"
        assert f"--config {written}" in line, line
        assert oct(written.stat().st_mode & 0o777) == "0o600"
        argv = line.split("run by hand on laptop: ", 1)[1].split()
        assert argv[0].endswith("guia-console"), argv
        proc = subprocess.run(link.hosts.cmd(link.hosts.laptop, *argv, "status", "--json"),
                              capture_output=True, text=True, timeout=30, cwd=REPO)  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        snap = json.loads(proc.stdout)
        assert snap["pose"] is not None, "the console sees the robot with the launcher's config"
        assert "brain" in snap["alive"], snap["alive"]

        def viewer_on_the_mesh() -> bool:
            log = link.tmp / "laptop-logs" / "viewer.log"
            return log.is_file() and "on the mesh" in log.read_text()

        wait_for(viewer_on_the_mesh, 20, "the laptop's viewer on the robot's mesh", period_s=0.2)
        time.sleep(3.0)  # its map queries time out after 2 s if the gateway refused them
        assert "exited" not in out.read_text(), out.read_text()
        viewer_log = (link.tmp / "laptop-logs" / "viewer.log").read_text()
        assert "map not (fully) drawn" not in viewer_log, viewer_log
    finally:
        os.killpg(launcher.pid, 15)
        launcher.wait(15)


def test_the_streams_are_thinned_on_the_wifi_and_the_events_are_not(link):
    """base/odom leaves the gateway at the manifest's rate; the sim sends it at 10 Hz."""
    got = link.hostile(link.config("counter"), "counter", listen_s=3.0)
    sent = len(link.recorder.samples("base/odom", since=got["since"], until=got["until"]))
    received = got["counts"].get("base/odom", 0)
    print(f"base/odom in 3 s: {sent} published on the robot, {received} crossed the wifi "
          f"(limit {POSE_LIMIT_HZ:g} Hz)")  # fmt: skip
    assert sent >= 25, f"the simulator sent {sent} poses in 3 s"
    assert received <= POSE_LIMIT_HZ * 3 + 2, (
        f"{received} poses crossed the wifi in 3 s ({sent} sent)"
    )
    assert received >= POSE_LIMIT_HZ * 3 - 4, f"only {received} poses crossed the wifi in 3 s"
    # Commands and their acks are events: a burst of commands is acked one by one.
    op = link.config("operator")
    for i in range(5):
        proc = link.console(op, "send", "auto", console_id=f"burst-{i}")
        assert proc.returncode == 0, proc.stderr
    acks = [
        s
        for s in link.recorder.samples("brain/command_ack")
        if s["msg"]["console_id"].startswith("burst-")
    ]
    assert len(acks) == 5


def test_only_the_gateway_listens_beyond_the_robots_loopback(link):
    """The robot's services and router listen on 127.0.0.1; on the wifi only 7448 (TLS)."""
    proc = subprocess.run(link.hosts.cmd(link.hosts.robot, "ss", "-tlnH"), capture_output=True,
                          text=True, timeout=10)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    local = sorted({line.split()[3] for line in proc.stdout.splitlines() if line.strip()})
    beyond = [a for a in local if not a.startswith(("127.", "[::1]"))]
    assert beyond == [f"{ROBOT_IP}:7448"], local
    # Plain Zenoh to the robot's router port from the laptop: nothing answers.
    proc = subprocess.run(
        link.hosts.cmd(link.hosts.laptop, PY, "-m", "guia_console.main", "--connect",
                       f"tcp/{ROBOT_IP}:7447", "--timeout-s=1", "send", "user"),
        capture_output=True, text=True, timeout=20, cwd=REPO,
    )  # fmt: skip
    assert proc.returncode == 2 and "cannot reach the robot" in proc.stderr, proc.stderr


def test_a_client_without_credentials_is_refused(link):
    for name, kwargs in (("nologin", {"login": False}), ("badpassword", {"password_of": "screen"})):
        proc = link.console(
            link.config(name, **kwargs), "send", "user", console_id=name, timeout_s=2.0
        )
        assert proc.returncode == 2, (name, proc.stdout, proc.stderr)
        assert f"cannot reach the robot at {GATEWAY}" in proc.stderr, (name, proc.stderr)
        assert not link.commands_from(name)


def test_a_wrong_certificate_is_refused(link):
    cases = (
        # A client certificate signed by another CA: the robot refuses it.
        ("roguecert", {"cert_dir": link.rogue}),
        # No client certificate at all, even with the operator's password.
        ("nocert", {"client_cert": False}),
        # The laptop trusts another CA (a fake robot): the laptop refuses the real one's.
        ("rogueca", {"ca_dir": link.rogue}),
    )
    for name, kwargs in cases:
        proc = link.console(
            link.config(name, **kwargs), "send", "user", console_id=name, timeout_s=2.0
        )
        assert proc.returncode == 2, (name, proc.stdout, proc.stderr)
        assert "cannot reach the robot" in proc.stderr, (name, proc.stderr)
        assert not link.commands_from(name)


def test_a_read_only_client_cannot_move_the_robot(link):
    screen = link.config("screen", user="screen")
    before = link.recorder.last_pose()
    proc = link.console(screen, "status", "--json", console_id="screen-1")
    assert proc.returncode == 0, proc.stderr
    snap = json.loads(proc.stdout)
    assert snap["pose"] is not None, "the read-only list gives the pose"
    assert snap["alive"] == [], "who is alive is not on the read-only list"
    for words in (("user",), ("teleop", "forward")):
        proc = link.console(screen, "send", *words, console_id="screen-1", timeout_s=2.0)
        assert proc.returncode == 2, (words, proc.stdout, proc.stderr)
        assert "no ack from the brain" in proc.stderr
    # A hostile client with the read-only login puts on the command keys and the base's.
    got = link.hostile(screen, "hostile-screen", listen_s=1.5)
    assert got["alive"] == []
    assert got["map_replies"] == 0, "the map's queryables are not on the read-only list"
    assert got["robot_saw"]["evil_replies"] == 0, "a fake map service answered on the robot"
    assert got["robot_saw"]["tour_replies"] == 1, got["robot_saw"]
    assert not [a for a in got["robot_saw"]["alive"] if "fake" in a], got["robot_saw"]["alive"]
    assert got["counts"].get("localizer/pose", 0) > 0
    assert "sensors/range" not in got["counts"] and "incidents" not in got["counts"]
    # Even the operator's login cannot bypass the brain and drive the base directly.
    got_op = link.hostile(link.config("operator"), "hostile-operator", listen_s=0.5)
    assert got_op["counts"].get("sensors/range", 0) > 0, "the operator reads everything"
    assert got_op["map_replies"] == 1, "the operator's viewer asks the map"
    assert got_op["robot_saw"]["evil_replies"] == 0, "the operator cannot serve the map either"
    assert not [a for a in got_op["robot_saw"]["alive"] if "fake" in a], got_op["robot_saw"][
        "alive"
    ]
    time.sleep(0.5)
    assert not link.commands_from("screen-1") and not link.commands_from("hostile-screen")
    sources = {s["msg"].get("source") for s in link.recorder.samples("base/teleop")}
    assert not sources & {"hostile-screen", "hostile-operator"}, sources
    turns = [
        s
        for s in link.recorder.samples("base/velocity")
        if s["msg"].get("angular_rad_s") == HOSTILE_TURN
    ]
    assert not turns, turns
    after = link.recorder.last_pose()
    assert (
        math.hypot(after["x_m"] - before["x_m"], after.get("y_m", 0) - before.get("y_m", 0)) < 0.02
    )


class Tui:
    """The console's TUI on the laptop, in a child process."""

    def __init__(self, link: Link, config: Path) -> None:
        argv = [PY, "-c", TUI, "--config", str(config), "--connect", GATEWAY, "tui"]
        self.proc = subprocess.Popen(link.hosts.cmd(link.hosts.laptop, *argv), stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)  # fmt: skip
        self.frames: list[dict] = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            if line.startswith("{"):
                self.frames.append(json.loads(line))

    def last(self) -> dict:
        assert self.proc.poll() is None, f"the TUI exited: {self.proc.stderr.read()[-2000:]}"  # type: ignore[union-attr]
        return self.frames[-1] if self.frames else {"status": "", "snap": None, "log": "", "t": 0.0}

    def send(self, line: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def close(self) -> None:
        if self.proc.poll() is None:
            self.send("quit")
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()


def moving_at(poses: list[dict], t: float, window_s: float = 0.3) -> float:
    """How far the robot's rim moved over `window_s` before `t` (robot side): travel plus turn."""
    inside = [p for p in poses if t - window_s <= p["t"] <= t]
    if len(inside) < 2:
        return 0.0
    a, b = inside[0]["msg"], inside[-1]["msg"]
    turn = math.remainder(b.get("yaw_rad", 0.0) - a.get("yaw_rad", 0.0), math.tau)
    return math.hypot(
        b["x_m"] - a["x_m"], b.get("y_m", 0) - a.get("y_m", 0)
    ) + ROBOT_RADIUS_M * abs(turn)


def test_cutting_the_link_stops_teleop_and_the_tour_goes_on(link):
    tui = Tui(link, link.config("operator"))
    rec = link.recorder
    try:
        wait_for(
            lambda: (tui.last()["snap"] or {}).get("pose"), 20, "the TUI connected across the link"
        )
        tui.send("press u")
        wait_for(lambda: "(user)" in tui.last()["status"], 10, "the TUI in user mode")
        # Teleop: hold `a` (spin left: the robot stays on the tour's first goal), then cut
        # the link while the key is still held.
        tui.send("hold a 12")
        wait_for(
            lambda: moving_at(rec.samples("base/odom"), time.monotonic()) > 0.03,
            10,
            "teleop moving",
        )
        time.sleep(0.5)
        t_cut = time.monotonic()
        link.hosts.cut()
        time.sleep(2.5)
        teleop = [
            s for s in rec.samples("base/teleop") if s["msg"].get("move") == "TELEOP_MOVE_SPIN_LEFT"
        ]
        last_teleop = max(s["t"] for s in teleop)
        assert last_teleop - t_cut < 0.5, "teleop went on reaching the base after the cut"
        poses = rec.samples("base/odom")
        # The base holds a move for teleop_timeout_s, then brakes (0.8 rad/s at 3 rad/s2: 0.27 s).
        # (Over 0.5 s: the rim moves 0.07 m turning; 0.3 s of odometry samples once
        # gave 0.0299 on a loaded machine.)
        assert moving_at(poses, t_cut, window_s=0.5) > 0.03, (
            "the robot was moving when the link dropped"
        )
        at_rest = last_teleop + TELEOP_TIMEOUT_S + 0.27 + 0.2
        assert moving_at(poses, at_rest + 0.5, window_s=0.5) < 0.005, (
            "the robot still moves after the timeout"
        )
        wait_for(lambda: "disconnected" in tui.last()["status"], 5, "the TUI shows the link lost")
        tui.send("hold a 0")
        link.hosts.restore()
        t_up = time.monotonic()
        wait_for(lambda: "disconnected" not in tui.last()["status"] and tui.last()["t"] > t_up + 0.5,
                 20, "the TUI reconnected")  # fmt: skip
        print(f"teleop: last move {last_teleop - t_cut:.2f} s after the cut; reconnected "
              f"{tui.last()['t'] - t_up:.1f} s after the link came back")  # fmt: skip

        # The tour: automatic mode, guide; cut the link on the long leg (entrada -> fondo).
        tui.send("press m")
        wait_for(lambda: "(automatic)" in tui.last()["status"], 10, "automatic mode")
        tui.send("press g")

        def leg_started() -> bool:
            return any(
                s["msg"].get("current_goal_id") == LONG_LEG_GOAL for s in rec.samples("brain/state")
            )

        wait_for(
            leg_started,
            45,
            f"the tour on its way to its second goal ({LONG_LEG_GOAL})",
            period_s=0.2,
        )
        wait_for(
            lambda: moving_at(rec.samples("base/odom"), time.monotonic(), 0.5) > 0.05, 10, "touring"
        )
        t_cut = time.monotonic()
        link.hosts.cut()
        time.sleep(1.0)
        tui.send("press u")  # typed into a dead link: must never reach the brain later
        wait_for(lambda: "disconnected" in tui.last()["status"], 6, "the TUI shows the link lost")
        time.sleep(max(0.0, t_cut + 5.0 - time.monotonic()))
        t_up = time.monotonic()
        during = rec.samples("base/odom", since=t_cut, until=t_up)
        # The robot's own traffic is not held up by the dead link (the gateway drops the laptop).
        gap_s = max(b["t"] - a["t"] for a, b in zip(during, during[1:], strict=False))
        assert gap_s < 0.6, f"the robot's poses stalled {gap_s:.2f} s while the link was down"
        travelled = sum(math.hypot(b["msg"]["x_m"] - a["msg"]["x_m"], b["msg"].get("y_m", 0) - a["msg"].get("y_m", 0))
                        for a, b in zip(during, during[1:], strict=False))  # fmt: skip
        assert travelled > 0.3, (
            f"the tour stopped with the link: {travelled:.2f} m in {t_up - t_cut:.1f} s"
        )
        link.hosts.restore()

        def current_pose() -> bool:
            frame = tui.last()
            pose = (frame["snap"] or {}).get("pose")
            if frame["t"] < t_up + 0.3 or "disconnected" in frame["status"] or not pose:
                return False
            robot = [p for p in rec.samples("base/odom") if p["t"] <= frame["t"]][-1]["msg"]
            return math.hypot(pose["x_m"] - robot["x_m"], pose["y_m"] - robot.get("y_m", 0)) < 0.15

        wait_for(
            current_pose, 20, "the TUI shows the robot's current pose after the link came back"
        )
        t_pose_back = tui.last()["t"]

        # The tour goes on to its goal; the TUI shows that state (not the one from before the cut).
        def arrived() -> list:
            return [s for s in rec.samples("brain/state", since=t_cut)
                    if s["msg"].get("current_goal_id") != LONG_LEG_GOAL or "arrived" in s["msg"].get("detail", "")]  # fmt: skip

        wait_for(
            arrived, 40, "the brain's next state of the tour after the link came back", period_s=0.2
        )

        def tui_shows_it() -> bool:
            latest = rec.samples("brain/state")[-1]["msg"]
            shown = (tui.last()["snap"] or {}).get("brain") or {}
            return (shown.get("current_goal_id"), shown.get("detail")) == (
                latest.get("current_goal_id"), latest.get("detail", ""))  # fmt: skip

        wait_for(tui_shows_it, 5, "the TUI shows the brain's current state")
        # No replayed command: nothing reached the brain since the cut; never user mode.
        assert not rec.samples("brain/command", since=t_cut), rec.samples(
            "brain/command", since=t_cut
        )
        states = rec.samples("brain/state", since=t_cut)
        assert all(s["msg"].get("mode") == "MODE_AUTOMATIC" for s in states), states
        assert not any(
            s["msg"].get("tour_finished") and not s["msg"].get("tour_completed") for s in states
        )
        details = [s["msg"].get("detail") for s in states]
        print(f"tour: {travelled:.2f} m during the {t_up - t_cut:.1f} s cut (poses at most {gap_s:.2f} s "
              f"apart on the robot); the TUI showed the current "
              f"pose {t_pose_back - t_up:.1f} s after the link came back; brain since the cut: {details}")  # fmt: skip
    finally:
        tui.close()
